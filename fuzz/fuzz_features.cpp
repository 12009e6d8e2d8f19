// libFuzzer target: the feature extractor fed by the laser and sonar free-area calculators,
// with fuzzer-chosen sensor configuration, scan geometry, range arrays (NaN, +-Inf, negative,
// huge), sonar rings and echo points, stamps jumping back and forth, and sensor_msgs
// LaserScan / PointCloud / PointCloud2 going through ros::serialization and the topo_em_ros
// conversions (toScanView, toPoints, transformPoints), the path recorded bags take.
//
// Asserted (abort() on violation): every FreeAreaReading finite and in range (fuzz_input.h),
// sonar areas within the ring's maximum, echo assignments accounting for every point, and
// every Observation with NaN exactly where `missing` says and finite values elsewhere.
//
// Input: a configuration block, then events until the input ends (fuzz/make_seeds.py writes
// examples). The byte layout is this file's code; nothing else depends on it.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <ros/serialization.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>

#include "fuzz_input.h"
#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/ros/conversions.h"

namespace topo_em {
namespace fuzz {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::size_t kMaxEvents = 48;
constexpr std::size_t kMaxBeams = 4096;

// ---- ROS wire format ---------------------------------------------------------------------
// ros::serialization resizes a vector to its length prefix before checking that the bytes are
// there, so a corrupt prefix allocates up to 16 GiB inside roscpp_serialization (rosbag's
// problem, not ours). Raw-byte messages are therefore walked first: every length prefix must
// fit in what is left. Anything that passes is handed to the real deserializer.
class WireCheck {
 public:
  explicit WireCheck(const std::vector<std::uint8_t>& b) : b_(b) {}
  bool skip(std::size_t n) {
    if (n > b_.size() - pos_) return false;
    pos_ += n;
    return true;
  }
  bool u32(std::uint32_t* v) {
    if (4 > b_.size() - pos_) return false;
    std::memcpy(v, b_.data() + pos_, 4);
    pos_ += 4;
    return true;
  }
  bool array(std::size_t element) {  // length prefix + fixed-size elements
    std::uint32_t n;
    return u32(&n) && (element == 0 || n <= (b_.size() - pos_) / element) && skip(std::size_t{n} * element);
  }
  bool string() { return array(1); }
  bool header() { return skip(12) && string(); }
  std::size_t pos() const { return pos_; }

 private:
  const std::vector<std::uint8_t>& b_;
  std::size_t pos_ = 0;
};

bool wireOkLaserScan(const std::vector<std::uint8_t>& b) {
  WireCheck w(b);
  return w.header() && w.skip(7 * 4) && w.array(4) && w.array(4);
}

bool wireOkPointCloud(const std::vector<std::uint8_t>& b) {
  WireCheck w(b);
  std::uint32_t channels;
  if (!w.header() || !w.array(12) || !w.u32(&channels)) return false;
  for (std::uint32_t c = 0; c < channels; ++c)
    if (!w.string() || !w.array(4)) return false;
  return true;
}

bool wireOkPointCloud2(const std::vector<std::uint8_t>& b) {
  WireCheck w(b);
  std::uint32_t fields;
  if (!w.header() || !w.skip(8) || !w.u32(&fields)) return false;
  for (std::uint32_t f = 0; f < fields; ++f)
    if (!w.string() || !w.skip(4 + 1 + 4)) return false;
  return w.skip(1 + 4 + 4) && w.array(1) && w.skip(1);
}

// Deserialises with the real roscpp code; false (as a subscriber would never see it) when the
// bytes run out. Extra bytes after the message are ignored, as rosbag does.
template <typename Msg>
bool deserialize(std::vector<std::uint8_t> bytes, bool (*wire_ok)(const std::vector<std::uint8_t>&), Msg* msg) {
  if (!wire_ok(bytes)) return false;
  try {
    ros::serialization::IStream in(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
    ros::serialization::deserialize(in, *msg);
  } catch (const ros::serialization::StreamOverrunException&) {
    return false;
  }
  return true;
}

// A message built field by field goes through serialise + deserialise: what a subscriber or a
// bag reader hands the callback.
template <typename Msg>
Msg roundTrip(const Msg& msg) {
  const std::uint32_t n = ros::serialization::serializationLength(msg);
  std::vector<std::uint8_t> buf(n);
  ros::serialization::OStream out(buf.data(), n);
  ros::serialization::serialize(out, msg);
  Msg back;
  ros::serialization::IStream in(buf.data(), n);
  ros::serialization::deserialize(in, back);
  return back;
}

// ---- configuration -----------------------------------------------------------------------

const char* const kSensorNames[] = {"laser", "sonar", "laser_rear", "l", "sonar_ring"};

core::FeatureExtractor::Params extractorParams(FuzzInput& in) {
  core::FeatureExtractor::Params p;
  p.sensors.clear();
  const int n = 1 + in.u8() % 3;
  for (int i = 0; i < n; ++i) {
    core::SensorConfig s;
    s.name = kSensorNames[in.u8() % 5];
    s.kind = in.flag() ? core::SensorKind::kSonar : core::SensorKind::kLaser;
    s.timeout = in.number(0.0, 3.0);
    s.max_range = in.number(0.0, 100.0);
    s.max_area = in.number(0.0, 3e4);
    p.sensors.push_back(s);
  }
  p.features.clear();
  for (const core::SensorConfig& s : p.sensors) {
    const std::uint8_t mask = in.u8();
    const std::vector<std::string> keys = core::FeatureExtractor::availableKeys(s.kind);
    for (std::size_t k = 0; k < keys.size(); ++k)
      if (mask & (1u << k)) p.features.push_back(s.name + "_" + keys[k]);
  }
  if (in.u8() == 0xff) p.features.push_back(in.str(24));  // anything at all: validate() must refuse or resolve it
  p.window = in.number(0.0, 4.0);
  p.min_count = in.u8() % 6;
  p.time_reset_threshold = in.number(0.0, 2.0);
  return p;
}

core::LaserFreeAreaCalculator::Params laserParams(FuzzInput& in) {
  core::LaserFreeAreaCalculator::Params p;
  p.max_range = in.number(0.0, 100.0);
  p.min_valid_beams = in.u8() % 24;
  p.min_valid_fraction = in.number(0.0, 1.0);
  p.min_returns = in.u8() % 4;
  p.nan_is_no_return = in.flag();
  p.jump_threshold = in.number(0.0, 3.0);
  // An invalid configuration is refused at start-up by the nodelet: compute() may assume valid.
  return p.validate().empty() ? p : core::LaserFreeAreaCalculator::Params();
}

// A Pioneer-like ring of 8 front transducers: the fallback when the fuzzed ring is invalid.
std::vector<core::SonarTransducer> defaultRing() {
  std::vector<core::SonarTransducer> ring;
  const double yaw[8] = {90, 50, 30, 10, -10, -30, -50, -90};
  for (double a : yaw) {
    const double rad = a * kPi / 180.0;
    ring.push_back({0.15 * std::cos(rad), 0.15 * std::sin(rad), rad, 0.26, 0.1, 5.0});
  }
  return ring;
}

core::SonarFreeAreaCalculator::Params sonarParams(FuzzInput& in) {
  core::SonarFreeAreaCalculator::Params p;
  const int n = 1 + in.u8() % 16;
  for (int i = 0; i < n; ++i) {
    core::SonarTransducer t;
    t.x = in.number(-0.5, 0.5);
    t.y = in.number(-0.5, 0.5);
    t.yaw = in.number(-7.0, 7.0);
    t.aperture = in.number(0.0, 3.2);
    t.min_range = in.number(0.0, 0.5);
    t.max_range = in.number(0.0, 8.0);
    p.transducers.push_back(t);
  }
  p.min_valid_transducers = in.u8() % 4;
  p.min_valid_fraction = in.number(0.0, 1.0);
  p.nan_is_no_echo = in.flag();
  if (!p.validate().empty()) {
    p.transducers = defaultRing();
    p.min_valid_transducers = 1;
    p.min_valid_fraction = 0.5;
  }
  return p;
}

// ---- events ------------------------------------------------------------------------------

struct Harness {
  core::FeatureExtractor extractor;
  core::LaserFreeAreaCalculator laser;
  core::SonarFreeAreaCalculator sonar;
  double max_sonar_area;
  double stamp = 0.0;

  Harness(const core::FeatureExtractor::Params& ep, const core::LaserFreeAreaCalculator::Params& lp,
          const core::SonarFreeAreaCalculator::Params& sp)
      : extractor(ep), laser(lp), sonar(sp), max_sonar_area(sonar.maxArea()) {
    FUZZ_CHECK(finite(max_sonar_area) && max_sonar_area >= 0.0);  // 0: radii so small that r^2 underflows
  }

  // Sensor name of the next add*(): one of the configured ones, or one nobody configured.
  std::string sensor(FuzzInput& in) {
    const auto& sensors = extractor.params().sensors;
    const std::uint8_t k = in.u8();
    return k % 8 < sensors.size() ? sensors[k % 8].name : std::string("unknown");
  }

  // Stamps mostly move forward by a scan period, sometimes back (bag loop), sometimes to
  // anything at all (NaN, Inf, 1e300).
  double nextStamp(FuzzInput& in) {
    const std::uint8_t how = in.u8();
    if (how < 192) {
      stamp += 0.02 + 0.2 * (how / 192.0);
    } else if (how < 224) {
      stamp -= in.number(0.0, 3.0);
    } else {
      stamp = in.number(-10.0, 1e4);
    }
    return stamp;
  }

  void addLaser(FuzzInput& in, const core::LaserFreeArea& reading) {
    const std::string name = sensor(in);
    const core::AddStatus s = extractor.addLaser(name, nextStamp(in), reading);
    FUZZ_CHECK(std::string(core::toString(s)) != "unknown");
  }

  void addSonar(FuzzInput& in, const core::SonarFreeArea& reading) {
    const std::string name = sensor(in);
    const core::AddStatus s = extractor.addSonar(name, nextStamp(in), reading);
    FUZZ_CHECK(std::string(core::toString(s)) != "unknown");
  }

  void laserView(FuzzInput& in) {
    core::LaserScanView v;
    v.angle_min = in.number(-kPi, kPi);
    v.angle_increment = in.number(-0.05, 0.05);
    v.range_min = in.number(0.0, 1.0);
    v.range_max = in.number(0.0, 100.0);
    const std::size_t n = in.u16() % kMaxBeams;
    const bool raw = in.flag();
    std::vector<float> ranges(n);
    for (float& r : ranges) r = raw ? in.rawFloat() : static_cast<float>(in.number(0.0, 100.0));
    v.ranges = ranges.data();
    v.size = n;
    const core::LaserFreeArea reading = laser.compute(v);
    checkLaserReading(reading, n);
    addLaser(in, reading);
  }

  void laserMessage(const sensor_msgs::LaserScan& msg, FuzzInput& in) {
    core::ScanGeometryStatus geometry;
    const core::LaserScanView v = toScanView(msg, &geometry);
    FUZZ_CHECK(v.size == 0 || v.size == msg.ranges.size());
    FUZZ_CHECK(std::string(core::toString(geometry)) != "unknown");
    const core::LaserFreeArea reading = laser.compute(v);
    checkLaserReading(reading, v.size);
    addLaser(in, reading);
  }

  void laserScanFields(FuzzInput& in) {
    sensor_msgs::LaserScan msg;
    msg.header.frame_id = in.str(8);
    msg.angle_min = static_cast<float>(in.number(-kPi, kPi));
    msg.angle_max = static_cast<float>(in.number(-kPi, kPi));
    msg.angle_increment = static_cast<float>(in.number(-0.05, 0.05));
    msg.range_min = static_cast<float>(in.number(0.0, 1.0));
    msg.range_max = static_cast<float>(in.number(0.0, 100.0));
    msg.ranges.resize(in.u16() % kMaxBeams);
    for (float& r : msg.ranges) r = static_cast<float>(in.number(0.0, 100.0));
    laserMessage(roundTrip(msg), in);
  }

  void laserScanBytes(FuzzInput& in) {
    sensor_msgs::LaserScan msg;
    if (deserialize(in.bytes(in.u16()), wireOkLaserScan, &msg)) laserMessage(msg, in);
  }

  void sonarRanges(FuzzInput& in) {
    // Usually one range per transducer; sometimes a sweep of the wrong size.
    const std::size_t ring = sonar.params().transducers.size();
    const std::uint8_t k = in.u8();
    const std::size_t n = k < 224 ? ring : k % 20;
    std::vector<double> ranges(n);
    for (double& r : ranges) r = in.number(0.0, 6.0);
    sonarReading(in, ranges);
  }

  void sonarReading(FuzzInput& in, const std::vector<double>& ranges) {
    const core::SonarFreeArea reading = sonar.compute(ranges);
    checkReading(reading, ranges.size());
    if (reading.usable) {
      // 1e-5, not rounding: sectorUnion is off by up to ~3e-6 (relative) for rings of nearly
      // coincident cones (apexes 1e-4 m apart, equal yaws), see
      // reproducers/features/near_coincident_cones_area_3e-6_above_max and fuzz/README.md.
      FUZZ_CHECK(reading.area <= max_sonar_area * (1.0 + 1e-5) + 1e-12);
    }
    addSonar(in, reading);
  }

  void echoes(FuzzInput& in, std::vector<core::Point2> points) {
    if (in.flag()) {
      geometry_msgs::Transform t;
      t.translation.x = in.number(-1.0, 1.0);
      t.translation.y = in.number(-1.0, 1.0);
      t.translation.z = in.number(-1.0, 1.0);
      // tf2 hands out normalised rotations only (it refuses NaN ones): a rotation about z.
      const double yaw = in.number(-kPi, kPi);
      if (!finite(yaw)) return;
      t.rotation.z = std::sin(0.5 * yaw);
      t.rotation.w = std::cos(0.5 * yaw);
      transformPoints(t, &points);
    }
    const core::SonarAssignment a = sonar.assignEchoes(points);
    const std::size_t ring = sonar.params().transducers.size();
    FUZZ_CHECK(a.points == points.size());
    FUZZ_CHECK(a.empty == points.empty());
    FUZZ_CHECK(a.ranges.size() == (points.empty() ? 0 : ring));
    if (a.by_index) {
      FUZZ_CHECK(a.assigned + a.non_finite == a.points);
      FUZZ_CHECK(a.outside_cones <= a.assigned);
    } else {
      FUZZ_CHECK(a.assigned + a.outside_cones + a.non_finite + a.shadowed == a.points);
      FUZZ_CHECK(a.assigned <= ring);
    }
    sonarReading(in, a.ranges);
  }

  void echoPoints(FuzzInput& in) {
    const std::size_t ring = sonar.params().transducers.size();
    const std::uint8_t k = in.u8();
    std::vector<core::Point2> points(k < 128 ? ring : k % 40);
    for (core::Point2& p : points) {
      p.x = in.number(-6.0, 6.0);
      p.y = in.number(-6.0, 6.0);
    }
    echoes(in, std::move(points));
  }

  void pointCloudFields(FuzzInput& in) {
    sensor_msgs::PointCloud msg;
    msg.points.resize(in.u8() % 40);
    for (auto& p : msg.points) {
      p.x = static_cast<float>(in.number(-6.0, 6.0));
      p.y = static_cast<float>(in.number(-6.0, 6.0));
      p.z = static_cast<float>(in.number(-1.0, 1.0));
    }
    const std::vector<core::Point2> points = toPoints(roundTrip(msg));
    FUZZ_CHECK(points.size() == msg.points.size());
    echoes(in, points);
  }

  void pointCloudBytes(FuzzInput& in) {
    sensor_msgs::PointCloud msg;
    if (!deserialize(in.bytes(in.u16()), wireOkPointCloud, &msg)) return;
    const std::vector<core::Point2> points = toPoints(msg);
    FUZZ_CHECK(points.size() == msg.points.size());
    echoes(in, points);
  }

  void pointCloud2(const sensor_msgs::PointCloud2& msg, FuzzInput& in) {
    const std::vector<core::Point2> points = toPoints(msg);
    FUZZ_CHECK(points.size() <= std::size_t{msg.width} * msg.height);
    echoes(in, points);
  }

  void pointCloud2Fields(FuzzInput& in) {
    sensor_msgs::PointCloud2 msg;
    msg.height = in.u8() % 4;
    msg.width = in.u8() % 40;
    const int fields = in.u8() % 5;
    const char* const names[] = {"x", "y", "z", "intensity"};
    for (int f = 0; f < fields; ++f) {
      sensor_msgs::PointField pf;
      pf.name = names[in.u8() % 4];
      pf.offset = in.u8() % 32;
      pf.datatype = in.u8() % 10;
      pf.count = in.u8() % 3;
      msg.fields.push_back(pf);
    }
    msg.is_bigendian = in.flag();
    msg.point_step = in.u8() % 40;
    // Mostly a layout that is nearly consistent (row padding, a few bytes more or less than
    // row_step * height): where the off-by-some bugs live. Sometimes anything.
    const std::uint8_t layout = in.u8();
    if (layout < 224) {
      msg.row_step = msg.point_step * msg.width + layout % 8;
      const long bytes = static_cast<long>(msg.row_step) * msg.height + static_cast<long>(in.u8() % 16) - 4;
      msg.data = in.bytes(static_cast<std::size_t>(std::max(0L, bytes)));
      msg.data.resize(static_cast<std::size_t>(std::max(0L, bytes)));  // short input: zeros
    } else {
      msg.row_step = in.u16() % 2048;
      msg.data = in.bytes(in.u16() % 4096);
    }
    msg.is_dense = in.flag();
    pointCloud2(roundTrip(msg), in);
  }

  void pointCloud2Bytes(FuzzInput& in) {
    sensor_msgs::PointCloud2 msg;
    if (deserialize(in.bytes(in.u16()), wireOkPointCloud2, &msg)) pointCloud2(msg, in);
  }

  void observe(FuzzInput& in) {
    const std::uint8_t how = in.u8();
    const double t = how < 200 ? stamp : in.number(stamp - 3.0, stamp + 3.0);
    const core::Observation o = extractor.observe(t);
    const std::size_t m = static_cast<std::size_t>(extractor.numFeatures());
    FUZZ_CHECK(o.names.size() == m && o.units.size() == m && o.missing.size() == m);
    FUZZ_CHECK(static_cast<std::size_t>(o.values.size()) == m);
    FUZZ_CHECK(o.sensor_status.size() == extractor.params().sensors.size());
    for (std::size_t f = 0; f < m; ++f) {
      const double v = o.values[static_cast<Eigen::Index>(f)];
      FUZZ_CHECK(o.missing[f] == std::isnan(v));
      FUZZ_CHECK(o.missing[f] || finite(v));
      if (!o.missing[f]) FUZZ_CHECK(v >= 0.0);  // areas, variances, ranges, ratios
    }
    FUZZ_CHECK(!finite(t) || finite(o.newest_reading_stamp));
    if (how == 0xff) extractor.reset();
  }
};

}  // namespace
}  // namespace fuzz
}  // namespace topo_em

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace topo_em::fuzz;
  FuzzInput in(data, size);
  const auto ep = extractorParams(in);
  const auto lp = laserParams(in);
  const auto sp = sonarParams(in);
  Harness h(ep, lp, sp);
  FUZZ_CHECK(h.extractor.ok() == ep.validate().empty());
  for (std::size_t e = 0; e < kMaxEvents && !in.empty(); ++e) {
    switch (in.u8() % 10) {
      case 0: h.laserView(in); break;
      case 1: h.laserScanFields(in); break;
      case 2: h.laserScanBytes(in); break;
      case 3: h.sonarRanges(in); break;
      case 4: h.echoPoints(in); break;
      case 5: h.pointCloudFields(in); break;
      case 6: h.pointCloudBytes(in); break;
      case 7: h.pointCloud2Fields(in); break;
      case 8: h.pointCloud2Bytes(in); break;
      default: h.observe(in); break;
    }
  }
  h.observe(in);
  return 0;
}

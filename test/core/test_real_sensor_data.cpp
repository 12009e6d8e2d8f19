// Free-area features on real robot data: the CARMEN laser logs and the UCI 24-sonar ring in
// $TOPO_EM_DATA_DIR (default <repo>/../shared/data). Skipped with a message when absent.
// Prints the per-log figures (scans, usable, free-area min/mean/max) for the README.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/core/carmen.h"
#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/io/carmen_file.h"
#include "../shared_data.h"

namespace topo_em {
namespace core {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

bool exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

struct Summary {
  std::size_t n = 0;
  double min = std::numeric_limits<double>::infinity();
  double max = -std::numeric_limits<double>::infinity();
  double sum = 0.0;
  void add(double v) {
    ++n;
    min = std::min(min, v);
    max = std::max(max, v);
    sum += v;
  }
  double mean() const { return n ? sum / static_cast<double>(n) : 0.0; }
};

const char* kLogs[] = {"acapulco", "aces", "belgioioso", "csail", "edmonton", "fhw", "freiburg-101",
                       "infinite-corridor", "intel", "orebro", "seattle"};

// FLASER records carry no maximum range. 81 m is above every SICK LMS return in these logs
// and below the 81.83/81.91 m "no return" codes, which therefore count at 81 m; the 50-51 m and
// 32.77 m plateaus of other configurations stay returns (they are below 81 m). The 10 m cap is
// the indoor variant reported next to it.
constexpr double kRangeMax = 81.0;
constexpr double kIndoorCap = 10.0;

TEST(RealCarmenLogs, EveryScanGivesAFiniteLaserFeatureVector) {
  const std::string dir = topo_em::test::sharedDataDir() + "/carmen";
  if (!exists(dir)) GTEST_SKIP() << "no CARMEN logs at " << dir << " (set TOPO_EM_DATA_DIR)";

  FeatureExtractor::Params fp;
  fp.sensors = {{"laser", SensorKind::kLaser, 1.0, kRangeMax, laserMaxFreeArea(kPi, kRangeMax)}};
  fp.features.clear();
  for (const std::string& key : FeatureExtractor::availableKeys(SensorKind::kLaser)) fp.features.push_back("laser_" + key);
  fp.window = 0.25;  // synthetic stamps 0.1 s apart: 3 scans a window
  fp.min_count = 1;
  LaserFreeAreaCalculator::Params capped;
  capped.max_range = kIndoorCap;
  const LaserFreeAreaCalculator full_range, indoor(capped);

  std::printf("%-18s %5s %5s %7s | %-28s | %-24s | %s\n", "log", "scans", "beams", "usable",
              "area [m^2] min/mean/max", "area<=10m min/mean/max", "no-return share");
  std::size_t total_scans = 0;
  for (const char* name : kLogs) {
    const std::string path = dir + "/" + name + "-corrected.log.gz";
    io::CarmenLog log;
    std::string error;
    ASSERT_TRUE(io::readCarmenLog(path, &log, &error)) << error;
    EXPECT_TRUE(log.errors.empty()) << name << ": " << log.errors.size() << " malformed lines, first: line "
                                    << (log.errors.empty() ? 0 : log.errors[0].first) << " "
                                    << (log.errors.empty() ? "" : log.errors[0].second);
    ASSERT_GE(log.lasers.size(), 237u) << name;  // the data README's smallest log
    if (std::string(name) == "intel") {
      EXPECT_EQ(log.lasers.size(), 910u);
    }
    if (std::string(name) == "freiburg-101") {
      EXPECT_EQ(log.lasers.size(), 292u);
    }

    FeatureExtractor fx(fp);
    ASSERT_TRUE(fx.ok()) << fx.error();
    const auto bounds = fx.featureBounds();
    Summary area, area_indoor, no_return;
    std::size_t usable = 0;
    CarmenScan scan;
    for (std::size_t i = 0; i < log.lasers.size(); ++i) {
      toScanView(log.lasers[i], 0.0, kRangeMax, &scan);
      const LaserFreeArea a = full_range.compute(scan.view);
      const LaserFreeArea b = indoor.compute(scan.view);
      ASSERT_TRUE(a.usable) << name << " scan " << i;
      ASSERT_TRUE(b.usable) << name << " scan " << i;
      ++usable;
      ASSERT_TRUE(std::isfinite(a.area) && a.area > 0.0 && a.area <= laserMaxFreeArea(kPi, kRangeMax))
          << name << " scan " << i << " area " << a.area;
      ASSERT_LE(b.area, laserMaxFreeArea(kPi, kIndoorCap));
      ASSERT_LE(b.area, a.area + 1e-9);  // capping never adds area
      area.add(a.area);
      area_indoor.add(b.area);
      no_return.add(a.max_range_ratio);

      const double stamp = 0.1 * static_cast<double>(i);
      ASSERT_EQ(fx.addLaser("laser", stamp, a), AddStatus::kAdded);
      const Observation o = fx.observe(stamp);
      for (Eigen::Index f = 0; f < o.values.size(); ++f) {
        ASSERT_FALSE(o.missing[f]) << name << " scan " << i << " " << o.names[f];
        ASSERT_TRUE(std::isfinite(o.values[f])) << name << " scan " << i << " " << o.names[f];
        ASSERT_GE(o.values[f], bounds.first[f]) << o.names[f];
        ASSERT_LE(o.values[f], bounds.second[f]) << o.names[f];
      }
    }
    total_scans += log.lasers.size();
    std::printf("%-18s %5zu %5zu %7zu | %8.1f %9.1f %9.1f | %6.1f %7.1f %7.1f | %.4f\n", name, log.lasers.size(),
                log.lasers.front().ranges.size(), usable, area.min, area.mean(), area.max, area_indoor.min,
                area_indoor.mean(), area_indoor.max, no_return.mean());
  }
  EXPECT_GT(total_scans, 6000u);
}

TEST(RealCarmenLogs, RealStampsNeverBreakTheWindows) {
  // These logs' stamps are real-world bad input: printed with 6 significant digits (equal for
  // seconds at a time in the 1e9 s logs), constant 0 (orebro), decreasing (infinite-corridor)
  // or briefly out of order (intel). Every scan must be accounted for and every observation
  // be finite or missing, never NaN where it claims a value.
  const std::string dir = topo_em::test::sharedDataDir() + "/carmen";
  if (!exists(dir)) GTEST_SKIP() << "no CARMEN logs at " << dir << " (set TOPO_EM_DATA_DIR)";
  FeatureExtractor::Params fp;
  fp.sensors = {{"laser", SensorKind::kLaser, 5.0, kRangeMax, laserMaxFreeArea(kPi, kRangeMax)}};
  fp.features = {"laser_area_mean", "laser_area_variance"};
  fp.min_count = 1;
  const LaserFreeAreaCalculator calc;
  std::printf("%-18s %6s %6s %10s %12s %7s\n", "log", "added", "dup", "out_order", "time_resets", "missing");
  for (const char* name : kLogs) {
    io::CarmenLog log;
    std::string error;
    ASSERT_TRUE(io::readCarmenLog(dir + "/" + name + "-corrected.log.gz", &log, &error)) << error;
    FeatureExtractor fx(fp);
    CarmenScan scan;
    std::size_t added = 0, missing = 0;
    for (const CarmenLaser& l : log.lasers) {
      toScanView(l, 0.0, kRangeMax, &scan);
      const AddStatus s = fx.addLaser("laser", l.timestamp, calc.compute(scan.view));
      if (s == AddStatus::kAdded || s == AddStatus::kTimeReset) ++added;
      const Observation o = fx.observe(l.timestamp);
      for (Eigen::Index f = 0; f < o.values.size(); ++f) {
        ASSERT_EQ(o.missing[f], std::isnan(o.values[f]));
        if (!o.missing[f]) {
          ASSERT_TRUE(std::isfinite(o.values[f]));
        }
      }
      if (o.missing[0]) ++missing;
    }
    const SensorCounters& c = fx.counters().sensors[0];
    EXPECT_EQ(c.messages, log.lasers.size());
    EXPECT_EQ(c.usable + c.duplicate + c.out_of_order, log.lasers.size()) << name;
    EXPECT_EQ(added, c.usable);
    std::printf("%-18s %6zu %6zu %10zu %12zu %7zu\n", name, added, c.duplicate, c.out_of_order, c.time_resets, missing);
  }
}

// The UCI ring: 24 transducers 15 degrees apart, Sensor1 facing forward. The dataset's notes
// number the reference angles 180, -165, -150, ...; which way that turns is settled by the data
// (test below): the robot follows the wall clockwise, so the wall is on its left, and the
// short-range sensors are 16-21, i.e. Sensor19 looks left (+90 degrees, REP 103) and the
// numbering runs clockwise: bearing(Sensor k) = -(k - 1) * 15 degrees.
// Ring radius 0.27 m (SCITOS G5 base, 0.58 m across) and min range 0.02 m are assumptions; the
// union area of this symmetric ring does not depend on the numbering direction at all.
std::vector<SonarTransducer> uciRing(double aperture) {
  std::vector<SonarTransducer> ring;
  for (int k = 0; k < 24; ++k) {
    SonarTransducer t;
    t.yaw = -k * 15.0 * kDeg;
    t.x = 0.27 * std::cos(t.yaw);
    t.y = 0.27 * std::sin(t.yaw);
    t.aperture = aperture;
    t.min_range = 0.02;
    t.max_range = 5.0;  // the data's "no echo" value
    ring.push_back(t);
  }
  return ring;
}

bool readUci(const std::string& path, std::vector<std::vector<double>>* rows, std::size_t* malformed) {
  std::ifstream in(path);
  if (!in) return false;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> row;
    while (std::getline(ss, cell, ',') && row.size() < 24) {
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      if (end == cell.c_str()) break;
      row.push_back(v);
    }
    if (row.size() == 24) {
      rows->push_back(row);
    } else {
      ++*malformed;
    }
  }
  return true;
}

TEST(RealSonarRing, UciFreeAreasAreFiniteAndPhysical) {
  const std::string path = topo_em::test::sharedDataDir() + "/sonar/uci_wall_following_sensor_readings_24.csv";
  if (!exists(path)) GTEST_SKIP() << "no UCI sonar data at " << path << " (set TOPO_EM_DATA_DIR)";
  std::vector<std::vector<double>> rows;
  std::size_t malformed = 0;
  ASSERT_TRUE(readUci(path, &rows, &malformed));
  EXPECT_EQ(malformed, 0u);
  EXPECT_EQ(rows.size(), 5456u);

  std::printf("%-12s %8s %8s | %-28s | %s\n", "cone", "rows", "usable", "area [m^2] min/mean/max", "max area");
  for (double aperture_deg : {15.0, 30.0}) {
    SonarFreeAreaCalculator::Params p;
    p.transducers = uciRing(aperture_deg * kDeg);
    ASSERT_EQ(p.validate(), "");
    const SonarFreeAreaCalculator calc(p);
    const double max_area = calc.maxArea();
    // Physical bound: the union of the cones at 5 m is inside the 5.27 m disc and, the cones
    // being disjoint for 15 degrees, equals their sum then.
    ASSERT_LE(max_area, kPi * 5.27 * 5.27);
    if (aperture_deg == 15.0) {
      EXPECT_NEAR(max_area, 24 * 0.5 * 15.0 * kDeg * 25.0, 1e-9);
    }

    FeatureExtractor::Params fp;
    fp.sensors = {{"sonar", SensorKind::kSonar, 1.0, 5.0, max_area}};
    fp.features.clear();
    for (const std::string& key : FeatureExtractor::availableKeys(SensorKind::kSonar)) fp.features.push_back("sonar_" + key);
    fp.window = 1.0;
    fp.min_count = 3;
    FeatureExtractor fx(fp);
    ASSERT_TRUE(fx.ok()) << fx.error();
    const auto bounds = fx.featureBounds();

    Summary area;
    std::size_t usable = 0, above_max = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const SonarFreeArea s = calc.compute(rows[i]);
      ASSERT_TRUE(s.usable) << "row " << i;
      ++usable;
      ASSERT_TRUE(std::isfinite(s.area)) << "row " << i;
      ASSERT_GT(s.area, 0.0);
      ASSERT_LE(s.area, max_area * (1.0 + 1e-12)) << "row " << i;
      ASSERT_GE(s.range_mean, 0.34 - 1e-12);  // the data's shortest echo
      ASSERT_LE(s.range_mean, 5.0);
      above_max += s.counts.above_max;
      area.add(s.area);
      const double stamp = static_cast<double>(i) / 9.0;  // 9 Hz
      fx.addSonar("sonar", stamp, s);
      const Observation o = fx.observe(stamp);
      for (Eigen::Index f = 0; f < o.values.size(); ++f) {
        ASSERT_EQ(o.missing[f], i < 2) << "row " << i;  // min_count 3
        if (o.missing[f]) continue;
        ASSERT_TRUE(std::isfinite(o.values[f]));
        ASSERT_GE(o.values[f], bounds.first[f]);
        ASSERT_LE(o.values[f], bounds.second[f]) << o.names[f];
      }
    }
    EXPECT_GT(above_max, 0u) << "the data holds 5.0xx m readings above the 5 m maximum";
    std::printf("%5.0f deg    %8zu %8zu | %7.2f %9.2f %9.2f | %.2f\n", aperture_deg, rows.size(), usable, area.min,
                area.mean(), area.max, max_area);
  }
}

TEST(RealSonarRing, UciNumberingRunsClockwise) {
  // Clockwise wall following keeps the wall on the robot's left: the transducer at +90 degrees
  // under our numbering (Sensor19) must read much shorter than the one at -90 (Sensor7).
  const std::string path = topo_em::test::sharedDataDir() + "/sonar/uci_wall_following_sensor_readings_24.csv";
  if (!exists(path)) GTEST_SKIP() << "no UCI sonar data at " << path << " (set TOPO_EM_DATA_DIR)";
  std::vector<std::vector<double>> rows;
  std::size_t malformed = 0;
  ASSERT_TRUE(readUci(path, &rows, &malformed));
  const std::vector<SonarTransducer> ring = uciRing(15.0 * kDeg);
  double left = 0.0, right = 0.0;
  for (const auto& r : rows) {
    for (int k = 0; k < 24; ++k) {
      const double bearing = std::remainder(ring[k].yaw, 2.0 * kPi);
      if (std::abs(bearing - 0.5 * kPi) < 1e-9) left += r[k];
      if (std::abs(bearing + 0.5 * kPi) < 1e-9) right += r[k];
    }
  }
  left /= static_cast<double>(rows.size());
  right /= static_cast<double>(rows.size());
  std::printf("mean range at +90 deg (Sensor19) %.2f m, at -90 deg (Sensor7) %.2f m\n", left, right);
  EXPECT_LT(left, 0.5 * right);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

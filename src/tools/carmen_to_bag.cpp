// carmen_to_bag: a CARMEN log (.log or .log.gz) as a ROS bag, so the nodelets can replay the
// Freiburg/Radish logs through rosbag play.
//
//   rosrun topo_em carmen_to_bag LOG(.log|.gz) OUT.bag [--labels CSV] [--odom-rate HZ] [--scan-rate HZ]
//
// Topics: /scan (the front laser as offline --carmen reads it: FLASER, or ROBOTLASER1 in a log
// without FLASER; frame laser), /rear_scan (RLASER, ROBOTLASER2; frame rear_laser),
// /odom (ODOM), /sonar (SONAR echo points in base_link), /tf (odom -> base_link from ODOM and
// from the lasers' odometry pose), /tf_static (base_link -> laser / rear_laser from PARAM
// robot_frontlaser_offset / robot_rearlaser_offset), /ground_truth_pose (FLASER corrected pose,
// frame map), /place_label (labels CSV: scan_index = 0-based order of the /scan records).
//
// Stamps: io::repairCarmenStamps puts all records on one clock, strictly increasing in file
// order across the kinds, so every topic is strictly increasing and the topics agree: usable
// ipc timestamps are kept and the bad ones among them interpolated between their neighbours;
// unusable ones (belgioioso, csail, infinite-corridor, orebro) are synthesised from file order at
// a nominal rate. One line on stdout says which, with the counts.
//
// Exit codes: 0 converted, 1 unreadable input (or unwritable bag), 2 bad arguments.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <ros/time.h>
#include <rosbag/bag.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>
#include <tf2_msgs/TFMessage.h>
#include <topo_em/PlaceLabel.h>

#include "topo_em/core/carmen.h"
#include "topo_em/io/carmen_file.h"

namespace topo_em {
namespace tools {

struct CarmenToBagOptions {
  std::string log_path;
  std::string bag_path;
  std::string labels_path;  ///< "" = no labels
  /// FLASER/RLASER carry no maximum range; PARAM robot_front_laser_max overrides this. It
  /// stays below SICK's 81.9 m "no return" code so those beams read as out of range [m].
  double default_laser_range_max = 81.0;
  double sonar_range_min = 0.0;  ///< [m]
  double sonar_range_max = 5.0;  ///< at or beyond: no echo [m]
  io::CarmenStampParams stamps;  ///< the stamp repair (synthesis rates: --odom-rate, --scan-rate)
};

struct CarmenToBagReport {
  std::map<std::string, std::size_t> messages;  ///< topic -> messages written
  std::size_t lines = 0;                        ///< log lines read
  std::vector<std::pair<std::size_t, std::string>> malformed;  ///< (1-based line, reason)
  io::CarmenStampReport stamps;    ///< what repairCarmenStamps did
  std::size_t bad_stamps = 0;      ///< records dropped: repaired stamp still not a ros::Time
  std::size_t label_rows = 0;      ///< labels CSV data rows
  std::vector<std::pair<std::size_t, std::string>> bad_label_rows;  ///< (1-based line, reason)
  /// ROBOTLASER1 records of a log that has FLASER: the same front laser again (CARMEN logs
  /// both), not written, as offline --carmen reads FLASER alone there.
  std::size_t front_duplicates_skipped = 0;
};

enum class CarmenToBagStatus { kOk = 0, kUnreadableInput = 1, kBadArguments = 2 };

namespace {

constexpr double kPi = 3.14159265358979323846;
// ros::Time holds uint32 seconds.
constexpr double kMaxStamp = 4294967295.0;  // [s]

// The repaired stamp as a ros::Time; false (record dropped, counted) only if the repair was
// given limits beyond what ros::Time holds. ros::Time(0) would mean "no stamp" to tf.
bool toStamp(double t, CarmenToBagReport* report, ros::Time* stamp) {
  if (!(std::isfinite(t) && t > 0.0 && t <= kMaxStamp) || ros::Time(t).isZero()) {
    ++report->bad_stamps;
    return false;
  }
  *stamp = ros::Time(t);
  return true;
}

geometry_msgs::Quaternion yawQuaternion(double yaw) {
  geometry_msgs::Quaternion q;
  q.z = std::sin(0.5 * yaw);
  q.w = std::cos(0.5 * yaw);
  return q;
}

// A planar CARMEN pose in the plane z = 0.
geometry_msgs::Pose toPose(const core::CarmenPose& p) {
  geometry_msgs::Pose pose;
  pose.position.x = p.x;
  pose.position.y = p.y;
  pose.orientation = yawQuaternion(p.theta);
  return pose;
}

geometry_msgs::TransformStamped transform(const ros::Time& stamp, const std::string& parent,
                                          const std::string& child, const core::CarmenPose& p) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform.translation.x = p.x;
  t.transform.translation.y = p.y;
  t.transform.rotation = yawQuaternion(p.theta);
  return t;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  std::string field;
  while (std::getline(ss, field, ',')) {
    while (!field.empty() && (field.back() == '\r' || field.back() == ' ')) field.pop_back();
    while (!field.empty() && field.front() == ' ') field.erase(0, 1);
    fields.push_back(field);
  }
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

// Labels CSV: a header naming columns scan_index and label. Returns false only when the file
// cannot be read or lacks those columns; bad rows are listed in the report.
bool readLabels(const std::string& path, std::vector<std::pair<long, std::string>>* labels,
                CarmenToBagReport* report, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot open";
    return false;
  }
  std::string line;
  if (!std::getline(in, line)) {
    *error = path + ": empty labels file";
    return false;
  }
  const std::vector<std::string> header = splitCsv(line);
  int index_col = -1, label_col = -1;
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == "scan_index") index_col = static_cast<int>(i);
    if (header[i] == "label") label_col = static_cast<int>(i);
  }
  if (index_col < 0 || label_col < 0) {
    *error = path + ": header lacks the columns scan_index and label";
    return false;
  }
  std::size_t line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line == "\r") continue;
    ++report->label_rows;
    const std::vector<std::string> f = splitCsv(line);
    const std::size_t need = static_cast<std::size_t>(std::max(index_col, label_col)) + 1;
    if (f.size() < need) {
      report->bad_label_rows.emplace_back(line_number, "too few columns");
      continue;
    }
    const std::string& idx = f[static_cast<std::size_t>(index_col)];
    char* end = nullptr;
    const long index = std::strtol(idx.c_str(), &end, 10);
    if (idx.empty() || *end != '\0' || index < 0) {
      report->bad_label_rows.emplace_back(line_number, "scan_index '" + idx + "' is not a count");
      continue;
    }
    const std::string& label = f[static_cast<std::size_t>(label_col)];
    if (label.empty()) {
      report->bad_label_rows.emplace_back(line_number, "empty label");
      continue;
    }
    labels->emplace_back(index, label);
  }
  if (in.bad()) {
    *error = path + ": read error";
    return false;
  }
  return true;
}

}  // namespace

/// Converts options.log_path into the bag options.bag_path (overwritten). Never throws.
/// kUnreadableInput with *error when the log or labels cannot be read or the bag not written.
CarmenToBagStatus convertCarmenToBag(const CarmenToBagOptions& options, CarmenToBagReport* report,
                                     std::string* error) {
  *report = CarmenToBagReport();
  io::CarmenLog log;
  if (!io::readCarmenLog(options.log_path, &log, error)) return CarmenToBagStatus::kUnreadableInput;
  report->lines = log.lines;
  report->malformed = log.errors;
  report->stamps = io::repairCarmenStamps(&log, options.stamps);
  if (!report->stamps.ok) {
    *error = "stamp repair: " + report->stamps.error;
    return CarmenToBagStatus::kBadArguments;
  }

  std::vector<std::pair<long, std::string>> labels;
  if (!options.labels_path.empty() && !readLabels(options.labels_path, &labels, report, error))
    return CarmenToBagStatus::kUnreadableInput;

  const double front_max = log.paramAsDouble("robot_front_laser_max", options.default_laser_range_max);
  const double rear_max = log.paramAsDouble("robot_rear_laser_max", options.default_laser_range_max);
  // CARMEN's laser offsets are along the robot's x axis; the rear laser looks backwards.
  const double front_offset = log.paramAsDouble("robot_frontlaser_offset", 0.0);
  const double rear_offset = log.paramAsDouble("robot_rearlaser_offset", 0.0);

  // Every record's stamp, ros::Time() where dropped; FLASER index -> stamp for the labels.
  auto stampsOf = [&](const auto& records) {
    std::vector<ros::Time> out(records.size());
    for (std::size_t k = 0; k < records.size(); ++k) toStamp(records[k].timestamp, report, &out[k]);
    return out;
  };
  const std::vector<ros::Time> laser_stamps = stampsOf(log.lasers);
  const std::vector<ros::Time> odom_stamps = stampsOf(log.odometry);
  const std::vector<ros::Time> sonar_stamps = stampsOf(log.sonars);
  // The front laser as offline --carmen reads it (feedCarmenLog): FLASER, or ROBOTLASER1 in a log
  // without FLASER; RLASER and ROBOTLASER2 are the rear laser. Labels index the front scans.
  bool any_flaser = false;
  for (const core::CarmenLaser& laser : log.lasers) any_flaser = any_flaser || laser.tag == "FLASER";
  const std::string front_tag = any_flaser ? "FLASER" : "ROBOTLASER1";
  enum class Role { kFront, kRear, kSkipped };
  auto role = [&](const core::CarmenLaser& laser) {
    if (laser.tag == front_tag) return Role::kFront;
    if (laser.tag == "RLASER" || laser.tag == "ROBOTLASER2") return Role::kRear;
    return Role::kSkipped;
  };
  std::vector<std::size_t> flaser_index(log.lasers.size(), 0);  // laser -> its index among the front scans
  std::size_t flasers = 0;
  bool has_front = false, has_rear = false;
  ros::Time first_stamp;
  auto seen = [&](const ros::Time& t) {
    if (!t.isZero() && (first_stamp.isZero() || t < first_stamp)) first_stamp = t;
  };
  for (std::size_t k = 0; k < log.lasers.size(); ++k) {
    const Role r = role(log.lasers[k]);
    if (r == Role::kFront) flaser_index[k] = flasers++;
    if (r == Role::kSkipped || laser_stamps[k].isZero()) continue;
    (r == Role::kRear ? has_rear : has_front) = true;
    seen(laser_stamps[k]);
  }
  for (const ros::Time& t : odom_stamps) seen(t);
  for (const ros::Time& t : sonar_stamps) seen(t);

  // Labels by FLASER index, written right after their scan.
  std::vector<std::vector<std::string>> labels_of(flasers);
  for (const auto& [index, label] : labels) {
    if (static_cast<std::size_t>(index) >= flasers) {
      report->bad_label_rows.emplace_back(0, "scan_index " + std::to_string(index) + " beyond the " +
                                                 std::to_string(flasers) + " " + front_tag + " scans");
      continue;
    }
    labels_of[static_cast<std::size_t>(index)].push_back(label);
  }

  // The records in file order, which is time order after the repair, so the bag's chunks are too.
  enum class Kind { kLaser, kOdometry, kSonar };
  struct Record {
    std::size_t line;
    Kind kind;
    std::size_t index;
  };
  std::vector<Record> order;
  order.reserve(log.lasers.size() + log.odometry.size() + log.sonars.size());
  auto line_at = [](const std::vector<std::size_t>& lines, std::size_t k) { return k < lines.size() ? lines[k] : 0; };
  for (std::size_t k = 0; k < log.lasers.size(); ++k) order.push_back({line_at(log.laser_lines, k), Kind::kLaser, k});
  for (std::size_t k = 0; k < log.odometry.size(); ++k)
    order.push_back({line_at(log.odometry_lines, k), Kind::kOdometry, k});
  for (std::size_t k = 0; k < log.sonars.size(); ++k) order.push_back({line_at(log.sonar_lines, k), Kind::kSonar, k});
  std::stable_sort(order.begin(), order.end(), [](const Record& a, const Record& b) { return a.line < b.line; });

  try {
    rosbag::Bag bag;
    bag.open(options.bag_path, rosbag::bagmode::Write);
    auto write = [&](const std::string& topic, const ros::Time& stamp, const auto& msg) {
      bag.write(topic, stamp, msg);
      ++report->messages[topic];
    };

    if (!first_stamp.isZero() && (has_front || has_rear)) {
      tf2_msgs::TFMessage tf;
      if (has_front) tf.transforms.push_back(transform(first_stamp, "base_link", "laser", {front_offset, 0.0, 0.0}));
      if (has_rear)
        tf.transforms.push_back(transform(first_stamp, "base_link", "rear_laser", {rear_offset, 0.0, kPi}));
      write("/tf_static", first_stamp, tf);
    }

    auto writeLaser = [&](std::size_t k) {
      const core::CarmenLaser& laser = log.lasers[k];
      const ros::Time& stamp = laser_stamps[k];
      const bool rear = role(laser) == Role::kRear;
      const bool flaser = laser.tag == "FLASER";
      core::CarmenScan scan;
      core::toScanView(laser, 0.0, rear ? rear_max : front_max, &scan);
      sensor_msgs::LaserScan msg;
      msg.header.stamp = stamp;
      msg.header.frame_id = rear ? "rear_laser" : "laser";
      msg.angle_min = static_cast<float>(scan.view.angle_min);
      msg.angle_increment = static_cast<float>(scan.view.angle_increment);
      msg.angle_max = static_cast<float>(
          scan.view.angle_min +
          scan.view.angle_increment * static_cast<double>(scan.ranges.empty() ? 0 : scan.ranges.size() - 1));
      msg.range_min = static_cast<float>(scan.view.range_min);
      msg.range_max = static_cast<float>(scan.view.range_max);
      msg.ranges = scan.ranges;
      msg.intensities.assign(laser.remissions.begin(), laser.remissions.end());
      if (msg.intensities.size() != msg.ranges.size()) msg.intensities.clear();
      write(rear ? "/rear_scan" : "/scan", stamp, msg);

      // ROBOTLASER's poses are the laser's, not the robot's odometry; only FLASER/RLASER give
      // odom -> base_link, and only FLASER's corrected pose is the ground truth of the scans.
      if (laser.has_config) return;
      tf2_msgs::TFMessage tf;
      tf.transforms.push_back(transform(stamp, "odom", "base_link", laser.odom_pose));
      write("/tf", stamp, tf);
      if (!flaser) return;
      geometry_msgs::PoseStamped pose;
      pose.header.stamp = stamp;
      pose.header.frame_id = "map";
      pose.pose = toPose(laser.pose);
      write("/ground_truth_pose", stamp, pose);
    };

    auto writeOdom = [&](std::size_t k) {
      const core::CarmenOdom& odom = log.odometry[k];
      const ros::Time& stamp = odom_stamps[k];
      nav_msgs::Odometry msg;
      msg.header.stamp = stamp;
      msg.header.frame_id = "odom";
      msg.child_frame_id = "base_link";
      msg.pose.pose = toPose(odom.pose);
      msg.twist.twist.linear.x = odom.tv;
      msg.twist.twist.angular.z = odom.rv;
      write("/odom", stamp, msg);
      tf2_msgs::TFMessage tf;
      tf.transforms.push_back(transform(stamp, "odom", "base_link", odom.pose));
      write("/tf", stamp, tf);
    };

    auto writeSonar = [&](std::size_t k) {
      const core::CarmenSonar& sonar = log.sonars[k];
      const ros::Time& stamp = sonar_stamps[k];
      sensor_msgs::PointCloud msg;
      msg.header.stamp = stamp;
      msg.header.frame_id = "base_link";
      const std::vector<core::SonarTransducer> ring =
          core::carmenSonarRing(sonar, options.sonar_range_min, options.sonar_range_max);
      for (std::size_t i = 0; i < ring.size() && i < sonar.ranges.size(); ++i) {
        const double r = sonar.ranges[i];
        if (!(r > ring[i].min_range && r < ring[i].max_range)) continue;  // no echo
        geometry_msgs::Point32 p;
        p.x = static_cast<float>(ring[i].x + r * std::cos(ring[i].yaw));
        p.y = static_cast<float>(ring[i].y + r * std::sin(ring[i].yaw));
        msg.points.push_back(p);
      }
      write("/sonar", stamp, msg);
    };

    for (const Record& r : order) {
      if (r.kind == Kind::kOdometry) {
        if (!odom_stamps[r.index].isZero()) writeOdom(r.index);
        continue;
      }
      if (r.kind == Kind::kSonar) {
        if (!sonar_stamps[r.index].isZero()) writeSonar(r.index);
        continue;
      }
      const Role laser_role = role(log.lasers[r.index]);
      if (laser_role == Role::kSkipped) {
        ++report->front_duplicates_skipped;
        continue;
      }
      const bool dropped = laser_stamps[r.index].isZero();
      if (!dropped) writeLaser(r.index);
      if (laser_role != Role::kFront) continue;
      for (const std::string& label : labels_of[flaser_index[r.index]]) {
        if (dropped) {
          report->bad_label_rows.emplace_back(
              0, "scan_index " + std::to_string(flaser_index[r.index]) + ": scan dropped");
          continue;
        }
        PlaceLabel msg;
        msg.header.stamp = laser_stamps[r.index];
        msg.header.frame_id = "base_link";
        msg.label = label;
        write("/place_label", msg.header.stamp, msg);
      }
    }
    bag.close();
  } catch (const std::exception& e) {
    *error = options.bag_path + ": " + e.what();
    return CarmenToBagStatus::kUnreadableInput;
  }
  return CarmenToBagStatus::kOk;
}

/// The report on stdout: malformed lines (count, first few with reasons), bad label rows, the
/// stamp line (kept or synthesised, with counts) and the one summary line.
void printReport(const CarmenToBagReport& report, std::ostream& out) {
  constexpr std::size_t kShown = 5;
  if (!report.malformed.empty()) {
    out << report.malformed.size() << " malformed line(s) skipped:\n";
    for (std::size_t i = 0; i < report.malformed.size() && i < kShown; ++i)
      out << "  line " << report.malformed[i].first << ": " << report.malformed[i].second << "\n";
    if (report.malformed.size() > kShown) out << "  ...\n";
  }
  if (!report.bad_label_rows.empty()) {
    out << report.bad_label_rows.size() << " label row(s) skipped:\n";
    for (std::size_t i = 0; i < report.bad_label_rows.size() && i < kShown; ++i) {
      const auto& [line, why] = report.bad_label_rows[i];
      out << "  " << (line > 0 ? "line " + std::to_string(line) + ": " : std::string()) << why << "\n";
    }
    if (report.bad_label_rows.size() > kShown) out << "  ...\n";
  }
  out << "carmen_to_bag: " << report.stamps.summary() << "\n";
  const io::CarmenStampCounts stamps = report.stamps.total();
  out << "carmen_to_bag:";
  for (const auto& [topic, n] : report.messages) out << " " << topic << "=" << n;
  out << " malformed_lines=" << report.malformed.size()
      << " stamps=" << (report.stamps.synthesised ? "synthesised" : "kept") << " stamps_kept=" << stamps.kept
      << " stamps_interpolated=" << stamps.interpolated << " stamps_extrapolated=" << stamps.extrapolated
      << " stamps_synthesised=" << stamps.synthesised << " bad_stamps=" << report.bad_stamps
      << " bad_label_rows=" << report.bad_label_rows.size()
      << " front_duplicates_skipped=" << report.front_duplicates_skipped << "\n";
}

}  // namespace tools
}  // namespace topo_em

#ifndef TOPO_EM_NO_MAIN
namespace {

const char* const kUsage = "usage: carmen_to_bag LOG(.log|.gz) OUT.bag [--labels CSV] [--odom-rate HZ] [--scan-rate HZ]\n";

const char* const kHelp = R"(
Converts a CARMEN log (plain or gzip) into a rosbag: FLASER (else ROBOTLASER1) -> /scan,
RLASER and ROBOTLASER2 -> /rear_scan (ROBOTLASER1 beside FLASER, the same laser, is skipped), ODOM -> /odom and /tf, SONAR -> /sonar, corrected pose -> /ground_truth_pose,
/tf_static from the laser offsets, --labels CSV (scan_index,...,label) -> /place_label.

Stamps: every record gets one stamp on a single clock, strictly increasing in file order over
all record kinds (so each topic is strictly increasing and the topics agree).
  usable log (at least half of its ipc timestamps finite, in (0, 2^32) s, in file order and not
  a repeat): those are kept; the others (0, negative, out of order, repeated) are interpolated
  linearly between the kept neighbours by position in the file. Equal stamps of two kinds are
  set 1 us apart (the record before a scan moves back, the scan keeps its stamp).
  unusable log: all stamps synthesised from file order: ODOM record j at (j + 1) / odom-rate
  when the log has at least 2 ODOM per laser record, else laser record j at (j + 1) / scan-rate;
  the other records evenly between. The real time scale of such a log is unknown.
  A line on stdout says which was done, with the counts (kept, interpolated, synthesised).

  --labels CSV      place labels by 0-based index of the /scan records (offline --carmen's)
  --odom-rate HZ    synthesis: ODOM rate (default 6.4, the median of the logs with usable stamps)
  --scan-rate HZ    synthesis: laser rate when there is no odometry stream (default 0.32: a
                    corrected log keeps one key scan every ~3 s)

Exit codes: 0 converted, 1 unreadable input or unwritable bag, 2 bad arguments.
)";

bool parseRate(const char* text, double* rate) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v) || v <= 0.0) return false;
  *rate = v;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using topo_em::tools::CarmenToBagStatus;
  topo_em::tools::CarmenToBagOptions options;
  std::vector<std::string> positional;
  auto bad = [](const std::string& why) {
    std::cerr << why << kUsage;
    return static_cast<int>(CarmenToBagStatus::kBadArguments);
  };
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--labels") {
      if (i + 1 >= argc || !options.labels_path.empty()) return bad("");
      options.labels_path = argv[++i];
    } else if (arg == "--odom-rate" || arg == "--scan-rate") {
      double* rate = arg == "--odom-rate" ? &options.stamps.odometry_rate : &options.stamps.scan_rate;
      if (i + 1 >= argc || !parseRate(argv[i + 1], rate)) return bad(arg + " needs a positive number [Hz]\n");
      ++i;
    } else if (arg == "-h" || arg == "--help") {
      std::cout << kUsage << kHelp;
      return 0;
    } else if (!arg.empty() && arg[0] == '-') {
      return bad("unknown option " + arg + "\n");
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() != 2 || positional[0] == positional[1]) return bad("");
  const std::string problem = options.stamps.validate();
  if (!problem.empty()) return bad(problem + "\n");
  options.log_path = positional[0];
  options.bag_path = positional[1];
  ros::Time::init();
  topo_em::tools::CarmenToBagReport report;
  std::string error;
  const CarmenToBagStatus status = topo_em::tools::convertCarmenToBag(options, &report, &error);
  if (status != CarmenToBagStatus::kOk) {
    std::cerr << "carmen_to_bag: " << error << "\n";
    return static_cast<int>(status);
  }
  topo_em::tools::printReport(report, std::cout);
  return 0;
}
#endif

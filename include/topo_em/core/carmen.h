// CARMEN log lines (the format of the Freiburg/Radish "corrected" logs) parsed into records.
// STL only; reading files (plain or gzip) is topo_em/io/carmen_file.h.
//
// Formats (CARMEN logger, carmen_logwrite_*; every message ends with
// "ipc_timestamp ipc_hostname logger_timestamp"):
//   PARAM name value [ipc_timestamp] hostname timestamp
//   ODOM x y theta tv rv accel ts host logger_ts
//   FLASER|RLASER n r_1..r_n x y theta odom_x odom_y odom_theta ts host logger_ts
//   ROBOTLASER1|ROBOTLASER2 laser_type start_angle field_of_view angular_resolution maximum_range
//       accuracy remission_mode n r_1..r_n n_rem rem_1..rem_nrem laser_pose_x laser_pose_y
//       laser_pose_theta robot_pose_x robot_pose_y robot_pose_theta laser_tv laser_rv
//       forward_safety_dist side_safety_dist turn_axis ts host logger_ts
//   SONAR cone_angle n r_1..r_n (x_i y_i theta_i) * n ts host logger_ts
// Comment lines (#...), blank lines and other messages (NEFF, SYNC, TRUEPOS, RAWLASER*, ...)
// are ignored, not errors.
#pragma once

#include <map>
#include <string>
#include <variant>
#include <vector>

#include "topo_em/core/free_area.h"

namespace topo_em {
namespace core {

struct CarmenPose {
  double x = 0.0;      ///< [m]
  double y = 0.0;      ///< [m]
  double theta = 0.0;  ///< [rad]
};

struct CarmenParam {
  std::string name;
  std::string value;  ///< the value tokens, joined by single spaces
};

struct CarmenOdom {
  CarmenPose pose;
  double tv = 0.0;     ///< [m/s]
  double rv = 0.0;     ///< [rad/s]
  double accel = 0.0;  ///< [m/s^2]
  double timestamp = 0.0;  ///< ipc timestamp [s]
  std::string host;
};

struct CarmenLaser {
  std::string tag;              ///< "FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2"
  std::vector<double> ranges;   ///< [m]
  std::vector<double> remissions;
  /// ROBOTLASER* carry the scan geometry; FLASER/RLASER do not (see carmenScanGeometry()).
  bool has_config = false;
  int laser_type = 0;
  double start_angle = 0.0;         ///< [rad]
  double field_of_view = 0.0;       ///< [rad]
  double angular_resolution = 0.0;  ///< [rad]
  double maximum_range = 0.0;       ///< [m]
  double accuracy = 0.0;            ///< [m]
  int remission_mode = 0;
  /// FLASER/RLASER: x y theta (the corrected pose in a corrected log); ROBOTLASER: laser_pose.
  CarmenPose pose;
  /// FLASER/RLASER: odom_x odom_y odom_theta (raw odometry); ROBOTLASER: robot_pose.
  CarmenPose odom_pose;
  double tv = 0.0, rv = 0.0;        ///< ROBOTLASER only [m/s], [rad/s]
  double forward_safety_dist = 0.0, side_safety_dist = 0.0, turn_axis = 0.0;  ///< ROBOTLASER only
  double timestamp = 0.0;           ///< ipc timestamp [s]
  std::string host;
};

struct CarmenSonar {
  double cone_angle = 0.0;             ///< full cone aperture [rad]
  std::vector<double> ranges;          ///< [m]
  std::vector<CarmenPose> offsets;     ///< transducer poses in the robot frame, one per range
  double timestamp = 0.0;              ///< ipc timestamp [s]
  std::string host;
};

/// A line that is valid but carries nothing we use (comment, blank, NEFF, SYNC, ...).
struct CarmenIgnored {
  std::string tag;  ///< first token, "" for blank and comment lines
};

using CarmenRecord = std::variant<CarmenIgnored, CarmenParam, CarmenOdom, CarmenLaser, CarmenSonar>;

struct CarmenParseResult {
  bool ok = false;
  std::string error;  ///< why not ok, e.g. "FLASER: expected 191 tokens for 180 readings, got 190"
  CarmenRecord record;
};

/// Parses one log line. Never throws. Malformed: wrong token count, a non-number where a number
/// belongs, NaN/Inf in any numeric field, a negative or absurd count (> 100000).
CarmenParseResult parseCarmenLine(const std::string& line);

/// Scan geometry of a laser record: ROBOTLASER's own start_angle / angular_resolution; FLASER
/// and RLASER carry none, so CARMEN's guess (carmen_laser_guess_*) for a SICK LMS over 180
/// degrees starting at -pi/2: n = 180 or 181 -> 1 degree steps, n = 360 or 361 -> 0.5 degree
/// steps (n = 180/360 stop one step short of +pi/2), other n -> pi / (n - 1).
struct CarmenScanGeometry {
  double angle_min = 0.0;        ///< [rad]
  double angle_increment = 0.0;  ///< [rad]
};
CarmenScanGeometry carmenScanGeometry(const CarmenLaser& laser);

/// The laser ranges as floats, kept alive next to the view that points into them.
struct CarmenScan {
  std::vector<float> ranges;
  LaserScanView view;  ///< points into ranges: do not copy a CarmenScan and use the copy's view
};
/// Builds a scan view: geometry per carmenScanGeometry(), range_min, and range_max =
/// the record's maximum_range if it has one, else `default_range_max` (CARMEN's FLASER default
/// is 80 m; a log's PARAM robot_front_laser_max may say otherwise).
void toScanView(const CarmenLaser& laser, double range_min, double default_range_max, CarmenScan* scan);

/// The transducer ring of a SONAR record: offsets as poses, record cone angle, the given ranges.
std::vector<SonarTransducer> carmenSonarRing(const CarmenSonar& sonar, double min_range, double max_range);

}  // namespace core
}  // namespace topo_em

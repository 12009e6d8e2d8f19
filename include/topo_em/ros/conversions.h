// Conversions between topo_em messages and the ROS-free core types. Free functions, no state,
// no master needed: unit-tested in test/ros/test_conversions.cpp.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <geometry_msgs/Transform.h>
#include <ros/time.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <tf2/buffer_core.h>

#include <topo_em/Observation.h>
#include <topo_em/State.h>
#include <topo_em/TopoMap.h>

#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/hmm.h"
#include "topo_em/core/topo_map.h"

namespace topo_em {

/// Seconds as a ros::Time; non-finite or negative values (which ros::Time rejects by throwing)
/// become time 0.
ros::Time toRosTime(double seconds);

/// The core's view of a LaserScan (no copy: it points into msg.ranges, which must outlive it) and
/// the scan's geometry check in *geometry. A scan whose array size or field of view contradicts
/// its angles gets size 0, so the core reports it unusable; a negative increment is processed.
core::LaserScanView toScanView(const sensor_msgs::LaserScan& msg, core::ScanGeometryStatus* geometry);

/// The free area of a LaserScan by `calc`, as the features nodelet and the offline tool read
/// scans. *geometry: the angle check of toScanView(), else compute()'s range-limit check; kOk and
/// kNegativeIncrement are usable scans, anything else is counted as bad scan geometry.
core::LaserFreeArea laserReading(const core::LaserFreeAreaCalculator& calc, const sensor_msgs::LaserScan& msg,
                                 core::ScanGeometryStatus* geometry);

/// The (x, y) of a sonar cloud's echo points, in the cloud's frame. For a PointCloud2, x and y
/// must be FLOAT32 or FLOAT64 fields inside point_step, and data must hold exactly
/// row_step * height bytes with row_step >= point_step * width; either byte order. A cloud
/// that breaks this gives no points and sets *malformed (if given); an empty one
/// (width * height = 0) gives no points and is not malformed.
std::vector<core::Point2> toPoints(const sensor_msgs::PointCloud& msg);
std::vector<core::Point2> toPoints(const sensor_msgs::PointCloud2& msg, bool* malformed = nullptr);

/// Applies `transform` (target <- cloud frame) to points in the plane z = 0.
void transformPoints(const geometry_msgs::Transform& transform, std::vector<core::Point2>* points);

/// Brings a cloud's points (in header.frame_id at header.stamp) into base_frame by tf, without
/// waiting; an empty frame_id or base_frame itself: already there. False with *error when tf has
/// no transform: the reading is dropped (the features nodelet and the offline tool count it).
bool cloudToBase(const tf2::BufferCore& tf, const std::string& base_frame, const std_msgs::Header& header,
                 std::vector<core::Point2>* points, std::string* error);

/// Core map -> message. header.stamp = map.stamp.
TopoMap toMsg(const core::TopoMap& map);

/// Message -> core map. False with *error when sizes disagree or the map fails
/// core::TopoMap::validate(); *map is untouched then.
bool fromMsg(const TopoMap& msg, core::TopoMap* map, std::string* error);

/// What each dimension of an observation is: names, units and physical bounds of the M features.
using core::FeatureSet;

/// An observation vector (NaN = missing) -> message. Missing features carry value 0 and
/// missing = true, so no NaN is ever published; non-finite bounds are published as 0.
Observation toObservationMsg(const std_msgs::Header& header, const FeatureSet& features,
                             const Eigen::VectorXd& values);

/// The feature set a message describes, in its order.
FeatureSet featureSet(const Observation& msg);

/// What observationToVector() found besides the values.
struct ObservationMatch {
  int observed = 0;          ///< features present, not missing and finite
  int absent = 0;            ///< expected features the message does not carry (-> missing)
  int non_finite = 0;        ///< features flagged present but NaN/Inf (-> missing)
  std::vector<std::string> unknown;  ///< features in the message that are not expected (ignored)
};

/// Message -> vector in the order of `feature_names`, by name: a feature the message lacks, or
/// flags missing, or carries as NaN/Inf, becomes NaN (the paper's empty set). Never fails.
ObservationMatch observationToVector(const Observation& msg, const std::vector<std::string>& feature_names,
                                     Eigen::VectorXd* values);


/// A forward-filter step -> State message. An update without a map (kNoMap) gives an empty belief.
State toStateMsg(const std_msgs::Header& header, const core::HmmUpdate& update, const core::HmmModel& model,
                 const ros::Time& map_stamp);

}  // namespace topo_em

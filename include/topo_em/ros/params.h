// Reading core Params structs from the ROS parameter server. Every default lives in the core
// struct (in-class initialisers); a parameter that is not set keeps it. A parameter that is set
// with the wrong type, or a struct that fails validate(), makes the reader return false with a
// message naming the parameter, so a nodelet refuses to start on bad configuration.
#pragma once

#include <string>
#include <vector>

#include <ros/node_handle.h>

#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/hmm.h"
#include "topo_em/core/transitions.h"

namespace topo_em {

/// Reads `name` into *value when it is set; leaves *value alone when not. False (and *error
/// names the parameter and the type found) when it is set with an incompatible type. An int is
/// accepted for a double.
bool readParam(const ros::NodeHandle& nh, const std::string& name, double* value, std::string* error);
bool readParam(const ros::NodeHandle& nh, const std::string& name, int* value, std::string* error);
bool readParam(const ros::NodeHandle& nh, const std::string& name, bool* value, std::string* error);
bool readParam(const ros::NodeHandle& nh, const std::string& name, std::string* value, std::string* error);
bool readParam(const ros::NodeHandle& nh, const std::string& name, std::vector<double>* value, std::string* error);
bool readParam(const ros::NodeHandle& nh, const std::string& name, std::vector<std::string>* value,
               std::string* error);

/// HMM localizer parameters (see core::HmmParams), under `nh` (e.g. ~hmm/...: pass pnh).
bool readParams(const ros::NodeHandle& nh, core::HmmParams* params, std::string* error);
/// Dynamic EM parameters (see core::DynamicEmParams; EM ones under em_*). The feature bounds
/// are not read here: they come with the observations (Feature.lower/upper), and the mapper
/// reads its optional ~feature_lower / ~feature_upper overrides itself. validate() is not
/// called, since the bounds are not known yet.
bool readParams(const ros::NodeHandle& nh, core::DynamicEmParams* params, std::string* error);
/// One sensor input of the features nodelet (an entry of ~sensors).
struct SensorInput {
  enum Type { kLaserScan, kSonarRange, kSonarPointCloud, kSonarPointCloud2 };
  std::string name;                 ///< feature prefix, e.g. "laser"
  std::string topic;                ///< relative topic name, e.g. "scan"
  Type type = kLaserScan;
  core::SensorKind kind = core::SensorKind::kLaser;
  core::LaserFreeAreaCalculator::Params laser;
  core::SonarFreeAreaCalculator::Params sonar;   ///< transducers in the base frame
  std::vector<std::string> transducer_frames;    ///< frame_id of each transducer (Range input)
};
const char* toString(SensorInput::Type type);  ///< "laser", "sonar_range", "sonar_pointcloud", "sonar_pointcloud2"

/// Everything the features nodelet reads.
struct FeaturesConfig {
  core::FeatureExtractor::Params extractor;  ///< sensors, features, window, min_count, ...
  std::vector<SensorInput> inputs;           ///< aligned with extractor.sensors
  std::string base_frame = "base_link";      ///< frame of the sonar geometry and the Observation
  std::string publish_on;                    ///< publish one observation per message of this sensor ("" = the first)
  double publish_rate = 0.0;                 ///< > 0: publish at this rate instead [Hz]
  /// publish_on messages closer than this to the last published one are not published on
  /// (core::StampDecimator) [s]; 0 = every message.
  double min_publish_interval = 0.0;
};

/// Reads ~sensors (required: a list of {name, type, topic, timeout, ...}), ~features, ~window,
/// ~min_count, ~time_reset_threshold, ~base_frame, ~publish_on, ~publish_rate,
/// ~min_publish_interval. See
/// launch/config/features.yaml for the format.
bool readParams(const ros::NodeHandle& nh, FeaturesConfig* config, std::string* error);

/// Transition estimation parameters (see core::TransitionParams).
bool readParams(const ros::NodeHandle& nh, core::TransitionParams* params, std::string* error);

}  // namespace topo_em

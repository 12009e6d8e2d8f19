// HMM localizer: TopoMap + Observation -> State (the forward filter of core/hmm.h).
// Convert, delegate, publish: the filter maths are in the core.
#include <memory>
#include <mutex>
#include <string>

#include <boost/make_shared.hpp>
#include <diagnostic_updater/diagnostic_updater.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>

#include <topo_em/Observation.h>
#include <topo_em/State.h>
#include <topo_em/TopoMap.h>

#include "topo_em/core/hmm.h"
#include "topo_em/io/map_file.h"
#include "topo_em/ros/conversions.h"
#include "topo_em/ros/diagnostics_timer.h"
#include "topo_em/ros/params.h"

namespace topo_em {

class LocalizerNodelet : public nodelet::Nodelet {
 public:
  // Unloaded while observations flow (every shutdown): a callback still running would use
  // state_pub_ and diagnostics_, which are destroyed before the subscribers. shutdown() waits
  // for it.
  ~LocalizerNodelet() override {
    map_sub_.shutdown();
    observation_sub_.shutdown();
    diagnostics_timer_.stop();
  }

 private:
  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    LocalizerNodeParams params;
    std::string error;
    if (!readParams(RosParamSource(pnh), &params, &error)) {
      NODELET_FATAL("%s; the localizer does not start", error.c_str());
      return;
    }
    map_file_ = params.map_file;
    filter_ = std::make_unique<core::HmmFilter>(params.hmm);

    if (!map_file_.empty()) {
      // Localisation-only mode: the saved map is the map; the live TopoMap topic is ignored.
      core::TopoMap map;
      if (!io::loadMap(map_file_, &map, &error)) {
        NODELET_FATAL("cannot load ~map_file '%s': %s", map_file_.c_str(), error.c_str());
        return;
      }
      const std::string problem = installMap(map, toRosTime(map.stamp));
      if (!problem.empty()) {  // the map topic is not read in this mode: no other map comes
        NODELET_FATAL("~map_file '%s' is not usable by the HMM (%s); the localizer does not start", map_file_.c_str(),
                      problem.c_str());
        filter_.reset();
        return;
      }
      NODELET_INFO("localisation-only mode: %d states, %d features from %s", map.numStates(), map.numFeatures(),
                   map_file_.c_str());
      if (params.publish_map) {  // latched: rviz's displays draw the map the States refer to
        map_pub_ = nh.advertise<TopoMap>("topo_map", 1, /*latch=*/true);
        map_pub_.publish(boost::make_shared<const TopoMap>(toMsg(map)));
      }
    } else {
      map_sub_ = nh.subscribe("topo_map", 1, &LocalizerNodelet::onMap, this);
    }
    state_pub_ = nh.advertise<State>("state", 100);
    observation_sub_ = nh.subscribe("observation", params.queue_size, &LocalizerNodelet::onObservation, this);

    diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
    diagnostics_->setHardwareID("none");
    diagnostics_->add("localizer", this, &LocalizerNodelet::diagnose);
    diagnostics_timer_ = startDiagnosticsTimer(nh, diagnostics_.get(), getName());
  }

  void onMap(const TopoMap::ConstPtr& msg) {
    try {
      core::TopoMap map;
      std::string error;
      if (!fromMsg(*msg, &map, &error)) {
        ++maps_rejected_;
        NODELET_WARN_THROTTLE(5.0, "TopoMap rejected (%s); keeping the previous map [%zu rejected]", error.c_str(),
                              maps_rejected_);
        return;
      }
      std::lock_guard<std::mutex> lock(mutex_);
      const std::string problem = installMap(map, msg->header.stamp);
      if (!problem.empty())
        NODELET_WARN_THROTTLE(5.0, "TopoMap not usable by the HMM (%s); keeping the previous map [%zu rejected]",
                              problem.c_str(), maps_rejected_);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "TopoMap callback: %s", e.what());
    }
  }

  // Caller holds mutex_ (or runs before the subscribers exist).
  // "" when installed; else why the HMM cannot use the map (counted), and the previous one stays.
  std::string installMap(const core::TopoMap& map, const ros::Time& stamp) {
    const std::string error = filter_->setMap(map);
    if (!error.empty()) {
      ++maps_rejected_;
      return error;
    }
    feature_names_ = map.feature_names;
    map_stamp_ = stamp;
    ++maps_installed_;
    return "";
  }

  void onObservation(const Observation::ConstPtr& msg) {
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      ++observations_;
      if (!filter_ || !filter_->hasMap()) {
        ++observations_without_map_;
        NODELET_DEBUG_THROTTLE(10.0, "no map yet: observation not localised");
        return;
      }
      if (!last_stamp_.isZero() && msg->header.stamp < last_stamp_) {
        // A rosbag loop or a restarted clock: the history no longer precedes this observation.
        ++time_jumps_;
        NODELET_WARN_THROTTLE(5.0, "observation time went back %.3f s: belief reset [%zu times]",
                              (last_stamp_ - msg->header.stamp).toSec(), time_jumps_);
        filter_->reset();
      }
      last_stamp_ = msg->header.stamp;
      Eigen::VectorXd o;
      const ObservationMatch match = observationToVector(*msg, feature_names_, &o);
      if (!match.unknown.empty()) {
        ++observations_with_unknown_features_;
        NODELET_WARN_THROTTLE(10.0, "observation carries %zu feature(s) the map does not have (first: %s): ignored",
                              match.unknown.size(), match.unknown.front().c_str());
      }
      const core::HmmUpdate update = filter_->update(o);
      if (update.status == core::HmmUpdateStatus::kAllUnlikely) {
        NODELET_WARN_THROTTLE(10.0, "observation unlikely under every state: belief kept from the prediction");
      }
      // A pointer: in-process subscribers share it, without serialisation (features nodelet).
      state_pub_.publish(boost::make_shared<const State>(toStateMsg(msg->header, update, filter_->model(), map_stamp_)));
      ++states_published_;
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "Observation callback: %s", e.what());
    }
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    const bool has_map = filter_ && filter_->hasMap();
    if (!filter_)
      status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "not started: bad configuration");
    else if (!has_map)
      status.summary(diagnostic_msgs::DiagnosticStatus::WARN, "waiting for a map");
    else
      status.summary(diagnostic_msgs::DiagnosticStatus::OK, "localising");
    status.add("states", has_map ? filter_->model().numStates() : 0);
    status.add("observations", observations_);
    status.add("observations without map", observations_without_map_);
    status.add("observations with unknown features", observations_with_unknown_features_);
    status.add("states published", states_published_);
    status.add("unlikely observations", filter_ ? filter_->unlikelySteps() : 0);
    status.add("time jumps back", time_jumps_);
    status.add("maps installed", maps_installed_);
    status.add("maps rejected", maps_rejected_);
    status.add("map file", map_file_);
  }

  std::mutex mutex_;
  std::unique_ptr<core::HmmFilter> filter_;
  std::vector<std::string> feature_names_;
  std::string map_file_;
  ros::Time map_stamp_;
  ros::Time last_stamp_;
  ros::Subscriber map_sub_, observation_sub_;
  ros::Publisher map_pub_;  // ~publish_map in localisation-only mode
  ros::Publisher state_pub_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::WallTimer diagnostics_timer_;
  std::size_t observations_ = 0, observations_without_map_ = 0, observations_with_unknown_features_ = 0;
  std::size_t states_published_ = 0, time_jumps_ = 0, maps_installed_ = 0, maps_rejected_ = 0;
};

}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::LocalizerNodelet, nodelet::Nodelet)

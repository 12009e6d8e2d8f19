// Mapper: Observation -> latched TopoMap, by the online dynamic EM of core/online_mapper.h.
// The subscriber only queues observations; a worker thread owns the mapper, feeds it and
// re-fits it on core::RefitSchedule (due every ~refit_period_observations observations or
// ~refit_period seconds of sensor time; run when the store grew by ~refit_growth or the map is
// ~refit_max_interval old: the offline tool's schedule), so a slow re-fit never drops or delays
// an observation.
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <boost/make_shared.hpp>
#include <diagnostic_updater/diagnostic_updater.h>
#include <dynamic_reconfigure/server.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>

#include <topo_em/LoadMap.h>
#include <topo_em/MapperConfig.h>
#include <topo_em/Observation.h>
#include <topo_em/SaveMap.h>
#include <topo_em/TopoMap.h>

#include "topo_em/core/em_kernels.h"
#include "topo_em/core/online_mapper.h"
#include "topo_em/core/worker_priority.h"
#include "topo_em/io/map_file.h"
#include "topo_em/ros/conversions.h"
#include "topo_em/ros/diagnostics_timer.h"
#include "topo_em/ros/params.h"

namespace topo_em {

class MapperNodelet : public nodelet::Nodelet {
 public:
  ~MapperNodelet() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    if (worker_.joinable()) worker_.join();
    if (node_.save_map_on_shutdown && mapper_ && mapper_->hasMap()) {
      std::string error;
      if (!io::saveMap(mapper_->map(), node_.map_file, &error)) ROS_ERROR("mapper: map not saved on shutdown: %s", error.c_str());
    }
  }

 private:
  struct Queued {
    Eigen::VectorXd values;
    double stamp;
  };

  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    std::string error;
    if (!readParams(RosParamSource(pnh), &node_, &error)) {
      NODELET_FATAL("%s; the mapper does not start", error.c_str());
      return;
    }
    // What dynamic_reconfigure changes at run time (node_ keeps the values read at start).
    params_ = node_.online;
    schedule_params_ = node_.refitSchedule();
    map_pub_ = nh.advertise<TopoMap>("topo_map", 1, /*latch=*/true);
    observation_sub_ = nh.subscribe("observation", node_.queue_size, &MapperNodelet::onObservation, this);
    save_srv_ = pnh.advertiseService("save_map", &MapperNodelet::onSave, this);
    load_srv_ = pnh.advertiseService("load_map", &MapperNodelet::onLoad, this);

    reconfigure_ = std::make_unique<dynamic_reconfigure::Server<MapperConfig>>(reconfigure_mutex_, pnh);
    MapperConfig config;  // the parameter server's values (read above) are the starting point
    config.entropy_threshold = params_.dynamic_em.entropy_threshold;
    config.em_delta_threshold = params_.dynamic_em.em.delta_threshold;
    config.refit_period_observations = schedule_params_.period_observations;
    config.refit_period = schedule_params_.period_seconds;
    config.refit_growth = schedule_params_.growth;
    config.refit_max_interval = schedule_params_.max_interval;
    config.sample_size = core::toString(params_.dynamic_em.sample_size);
    config.covariance_type = core::toString(params_.dynamic_em.em.covariance_type);
    reconfigure_->updateConfig(config);
    reconfigure_->setCallback([this](MapperConfig& c, uint32_t level) { onReconfigure(c, level); });

    diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
    diagnostics_->setHardwareID("none");
    diagnostics_->add("mapper", this, &MapperNodelet::diagnose);
    diagnostics_timer_ = startDiagnosticsTimer(nh, diagnostics_.get(), getName());
    worker_ = std::thread(&MapperNodelet::work, this);
  }

  void onReconfigure(MapperConfig& config, uint32_t /*level*/) {
    std::lock_guard<std::mutex> lock(mutex_);
    // The .cfg's ranges keep these valid; the clamps are for a hand-made set_parameters call.
    schedule_params_.period_observations = std::max(1, config.refit_period_observations);
    schedule_params_.period_seconds = std::max(0.0, config.refit_period);
    schedule_params_.growth = std::max(0.0, config.refit_growth);
    schedule_params_.max_interval = std::max(0.0, config.refit_max_interval);
    // Against the newest values asked for: those still pending (not taken by the worker yet),
    // else those it is applying, else those in use. A change taken back before the worker saw it
    // must not stay pending.
    const core::OnlineMapperParams& in_use = applying_ ? applying_params_ : params_;
    const core::OnlineMapperParams& latest = params_changed_ ? pending_params_ : in_use;
    core::OnlineMapperParams changed = latest;
    core::DynamicEmParams& em = changed.dynamic_em;
    em.entropy_threshold = config.entropy_threshold;
    em.em.delta_threshold = config.em_delta_threshold;
    // A string parameter takes any text (the enum only guides the GUI): refused below.
    std::string problem = param_tables::sampleSizeFromString(config.sample_size, &em.sample_size);
    if (problem.empty()) problem = param_tables::covarianceTypeFromString(config.covariance_type, &em.em.covariance_type);
    const core::DynamicEmParams now = latest.dynamic_em;
    const auto same = [](const core::DynamicEmParams& a, const core::DynamicEmParams& b) {
      return a.entropy_threshold == b.entropy_threshold && a.em.delta_threshold == b.em.delta_threshold &&
             a.sample_size == b.sample_size && a.em.covariance_type == b.em.covariance_type;
    };
    if (problem.empty() && same(em, now)) return;  // also the call setCallback() makes with the values just read
    if (problem.empty()) problem = mapper_ ? changed.validate() : changed.dynamic_em.em.validate();
    if (!problem.empty()) {
      NODELET_WARN("reconfigure refused: %s", problem.c_str());
      config.entropy_threshold = now.entropy_threshold;
      config.em_delta_threshold = now.em.delta_threshold;
      config.sample_size = core::toString(now.sample_size);
      config.covariance_type = core::toString(now.em.covariance_type);
      return;
    }
    if (!mapper_) {
      params_ = changed;  // no mapper yet: it will be built with these
      return;
    }
    if (same(em, in_use.dynamic_em)) {  // back to the values in use (or being applied)
      params_changed_ = false;
      return;
    }
    pending_params_ = changed;  // params_ (with the first observation's feature bounds) + config
    params_changed_ = true;
  }

  void onObservation(const Observation::ConstPtr& msg) {
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      ++observations_;
      if (features_.size() == 0) {
        std::string error;
        if (!initialiseFeatures(*msg, &error)) {
          ++observations_rejected_;
          NODELET_WARN_THROTTLE(5.0, "cannot start mapping: %s", error.c_str());
          return;
        }
      }
      Queued q;
      const ObservationMatch match = observationToVector(*msg, features_.names, &q.values);
      if (!match.unknown.empty()) {
        ++observations_with_unknown_features_;
        NODELET_WARN_THROTTLE(10.0, "observation carries %zu feature(s) the map does not have (first: %s): ignored; "
                              "restart the mapper to map with a new feature set", match.unknown.size(),
                              match.unknown.front().c_str());
      }
      q.stamp = msg->header.stamp.toSec();
      if (queue_.size() >= kMaxQueued) {
        queue_.pop_front();
        ++observations_overflowed_;
        NODELET_WARN_THROTTLE(5.0, "mapper worker is behind: oldest queued observation dropped [%zu]",
                              observations_overflowed_);
      }
      queue_.push_back(std::move(q));
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "Observation callback: %s", e.what());
      return;
    }
    wake_.notify_one();
  }

  // Caller holds mutex_. The first observation fixes the feature set (or ~features does).
  bool initialiseFeatures(const Observation& msg, std::string* error) {
    FeatureSet set;
    *error = core::selectFeatures(featureSet(msg), node_.features, node_.feature_lower, node_.feature_upper, &set);
    if (!error->empty()) return false;
    params_.dynamic_em.feature_lower = set.lower;
    params_.dynamic_em.feature_upper = set.upper;
    const std::string problem = params_.validate();
    if (!problem.empty()) {
      *error = problem;
      return false;
    }
    features_ = set;
    mapper_ = std::make_unique<core::OnlineMapper>(params_, set.names, set.units);
    NODELET_INFO("mapping %zu features (first: %s); EM kernels: %s (TOPO_EM_EM_KERNEL forces one)", set.size(),
                 set.names.front().c_str(), core::em_kernels::kernelName().c_str());
    if (node_.load_map_on_start && !node_.map_file.empty()) {
      std::string message;
      if (loadLocked(node_.map_file, &message)) NODELET_INFO("%s", message.c_str());
      else NODELET_ERROR("~load_map_on_start: %s", message.c_str());
    }
    return true;
  }

  // Lock order: mapper_mutex_ (owner of *mapper_ while it is used) before mutex_ (queue,
  // counters, flags). The subscriber callback takes mutex_ only, so it never waits for a re-fit.
  void work() {
    // Re-fits are background work: below the manager's other threads, whose features and
    // localizer callbacks make the scan -> State latency (core/worker_priority.h says why idle).
    const std::string problem = core::applyToThisThread(node_.worker);
    if (!problem.empty()) NODELET_WARN("re-fit thread: %s", problem.c_str());
    {
      std::lock_guard<std::mutex> lock(mutex_);
      worker_scheduling_ = core::describeThisThread();
    }
    while (true) {
      std::deque<Queued> batch;
      bool rebuild = false;  // new thresholds from dynamic_reconfigure
      core::OnlineMapperParams rebuild_params;
      core::RefitScheduleParams schedule;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [this] { return stop_ || !queue_.empty(); });
        if (stop_) return;
        batch.swap(queue_);
        rebuild = params_changed_;
        if (rebuild) applying_params_ = rebuild_params = pending_params_;
        applying_ = rebuild;
        params_changed_ = false;
        schedule = schedule_params_;
      }
      // No exception may end this thread (std::terminate would take the manager down): a
      // batch that throws (bad_alloc in a re-fit) is logged and counted, the next one runs.
      try {
        std::lock_guard<std::mutex> mapper_lock(mapper_mutex_);
        if (rebuild) {
          const std::string problem = mapper_->setParams(rebuild_params);
          std::lock_guard<std::mutex> lock(mutex_);
          applying_ = false;
          if (problem.empty()) params_ = rebuild_params;
          else NODELET_WARN("reconfigure not applied: %s", problem.c_str());
        }
        // Re-fit at the same observations whatever the batch sizes (how far the worker lags): the
        // map then depends on the observation sequence only, and equals the offline tool's at
        // every re-fit (the tool adds one searched re-fit at the end of a recording).
        for (const Queued& q : batch) {
          mapper_->addObservation(q.values, q.stamp);
          if (schedule_.observe(q.stamp, mapper_->dynamicEm().storeSize(), schedule) ==
              core::RefitSchedule::Decision::kRefit)
            refit();
        }
        std::lock_guard<std::mutex> lock(mutex_);
        refits_skipped_ = schedule_.skipped();
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        applying_ = false;
        ++worker_errors_;
        NODELET_ERROR_THROTTLE(5.0, "re-fit thread: %s [%zu errors]", e.what(), worker_errors_);
      }
    }
  }

  // Caller holds mapper_mutex_ (which orders the map publications: the worker's and load_map's).
  // The map is converted and published outside mutex_: the Observation callback waits for
  // mutex_, and this thread runs below it (SCHED_IDLE), so it must not be preempted holding it.
  void refit() {
    const ros::WallTime start = ros::WallTime::now();
    const core::FitResult result = mapper_->refit();
    const double ms = (ros::WallTime::now() - start).toSec() * 1e3;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++refits_;
      last_refit_ms_ = ms;
      if (!result.fitted) {
        last_fit_message_ = result.message;
        return;
      }
      last_fit_message_.clear();
      if (result.hit_outer_cap || !result.report.converged) ++refits_unconverged_;
      if (result.searched) ++refits_searched_;
      autocorrelation_time_ = result.autocorrelation_time;
      effective_observations_ = result.effective_observations;
      num_states_ = mapper_->map().numStates();
    }
    // A pointer: the localizer in this manager gets this message itself, not a deserialised copy
    // (latched, it is still serialised once for the latch and for subscribers in other processes).
    map_pub_.publish(boost::make_shared<const TopoMap>(toMsg(mapper_->map())));
    NODELET_DEBUG("re-fit: %d states, %d EM iterations, %.1f ms", result.num_states, result.report.em_iterations, ms);
  }

  bool loadLocked(const std::string& filename, std::string* message) {
    core::TopoMap map;
    std::string error;
    if (!io::loadMap(filename, &map, &error)) {
      *message = "map not loaded, keeping the running map: " + error;
      return false;
    }
    if (!io::checkCompatible(map, features_.names, &error)) {
      *message = "map not loaded, keeping the running map: " + error;
      return false;
    }
    const std::string problem = mapper_->setMap(map);
    if (!problem.empty()) {
      *message = "map not loaded, keeping the running map: " + problem;
      return false;
    }
    num_states_ = mapper_->map().numStates();
    map_pub_.publish(boost::make_shared<const TopoMap>(toMsg(mapper_->map())));
    *message = "loaded " + std::to_string(map.numStates()) + " states from " + filename;
    return true;
  }

  bool onSave(SaveMap::Request& req, SaveMap::Response& res) {
    try {
      const std::string filename = req.filename.empty() ? node_.map_file : req.filename;
      std::lock_guard<std::mutex> mapper_lock(mapper_mutex_);
      std::lock_guard<std::mutex> lock(mutex_);
      if (filename.empty()) {
        res.message = "no filename given and ~map_file is empty";
      } else if (!mapper_ || !mapper_->hasMap()) {
        res.message = "no map yet";
      } else {
        std::string error;
        res.success = io::saveMap(mapper_->map(), filename, &error);
        res.message = res.success ? "saved " + std::to_string(mapper_->map().numStates()) + " states to " + filename
                                  : error;
      }
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
    }
    if (res.success) NODELET_INFO("save_map: %s", res.message.c_str());
    else NODELET_WARN("save_map: %s", res.message.c_str());
    return true;
  }

  bool onLoad(LoadMap::Request& req, LoadMap::Response& res) {
    try {
      const std::string filename = req.filename.empty() ? node_.map_file : req.filename;
      std::lock_guard<std::mutex> mapper_lock(mapper_mutex_);
      std::lock_guard<std::mutex> lock(mutex_);
      if (!mapper_) res.message = "the mapper has not seen an observation yet, so its feature set is unknown";
      else res.success = loadLocked(filename, &res.message);
    } catch (const std::exception& e) {
      res.success = false;
      res.message = e.what();
    }
    if (res.success) NODELET_INFO("load_map: %s", res.message.c_str());
    else NODELET_WARN("load_map: %s", res.message.c_str());
    return true;
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!mapper_) {
      status.summary(diagnostic_msgs::DiagnosticStatus::WARN, "waiting for observations");
    } else if (worker_errors_ > 0) {
      status.summaryf(diagnostic_msgs::DiagnosticStatus::ERROR, "re-fit thread failed on %zu batches (see the log)",
                      worker_errors_);
    } else if (!last_fit_message_.empty()) {
      status.summary(diagnostic_msgs::DiagnosticStatus::WARN, last_fit_message_);
    } else if (queue_.size() > 10 * static_cast<std::size_t>(schedule_params_.period_observations)) {
      // Ten re-fit periods not yet taken by the worker: the CPU is saturated (a SCHED_IDLE
      // re-fit thread then gets ~0.3 % of a core) or a re-fit is slower than the observations.
      status.summaryf(diagnostic_msgs::DiagnosticStatus::WARN, "re-fit thread behind: %zu observations queued",
                      queue_.size());
    } else {
      status.summary(diagnostic_msgs::DiagnosticStatus::OK, "mapping");
    }
    status.add("observations", observations_);
    status.add("observations rejected", observations_rejected_);
    status.add("observations with unknown features", observations_with_unknown_features_);
    status.add("observations dropped (worker behind)", observations_overflowed_);
    status.add("queued", queue_.size());
    status.add("refits", refits_);
    status.add("refits skipped (store grew < refit_growth, map < refit_max_interval old)", refits_skipped_);
    status.add("refits not converged", refits_unconverged_);
    status.add("refits with a state search", refits_searched_);
    status.add("re-fit thread scheduling", worker_scheduling_);
    status.add("re-fit thread errors (batches dropped)", worker_errors_);
    status.add("last refit [ms]", last_refit_ms_);
    status.add("states", num_states_);
    status.add("autocorrelation time [observations]", autocorrelation_time_);
    status.add("effective observations", effective_observations_);
    // Which of EM's kernels this CPU runs (em_kernels.h): re-fit times from two machines compare
    // only with it.
    status.add("EM kernels", core::em_kernels::kernelName());
  }

  static constexpr std::size_t kMaxQueued = 100000;

  std::mutex mapper_mutex_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::thread worker_;
  bool stop_ = false;
  std::deque<Queued> queue_;
  core::OnlineMapperParams params_;
  core::OnlineMapperParams pending_params_;  // dynamic_reconfigure's, for the worker (params_changed_)
  bool params_changed_ = false;
  // What the worker took from pending_params_ and is applying (mapper_->setParams, outside mutex_).
  core::OnlineMapperParams applying_params_;
  bool applying_ = false;
  std::unique_ptr<core::OnlineMapper> mapper_;
  FeatureSet features_;
  MapperNodeParams node_;  // the private parameters as read at start
  core::RefitScheduleParams schedule_params_;  // node_'s, then dynamic_reconfigure's
  std::string worker_scheduling_ = "not started";  // what the re-fit thread runs at
  core::RefitSchedule schedule_;  // worker only (under mapper_mutex_)
  int num_states_ = 0;
  double autocorrelation_time_ = 1.0, effective_observations_ = 0.0;  // of the last re-fit (FitResult)
  std::string last_fit_message_;
  double last_refit_ms_ = 0.0;
  std::size_t observations_ = 0, observations_rejected_ = 0, observations_with_unknown_features_ = 0;
  std::size_t observations_overflowed_ = 0, refits_ = 0, refits_unconverged_ = 0;
  std::size_t refits_searched_ = 0, refits_skipped_ = 0;
  std::size_t worker_errors_ = 0;  // batches the re-fit thread dropped on an exception

  ros::Publisher map_pub_;
  ros::Subscriber observation_sub_;
  ros::ServiceServer save_srv_, load_srv_;
  boost::recursive_mutex reconfigure_mutex_;
  std::unique_ptr<dynamic_reconfigure::Server<MapperConfig>> reconfigure_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::WallTimer diagnostics_timer_;
};

}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::MapperNodelet, nodelet::Nodelet)

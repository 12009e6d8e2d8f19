// Features: LaserScan and sonar rings (Range / PointCloud / PointCloud2) -> Observation.
// Converts each message into the core's per-reading free area (core/free_area.h), puts the
// readings of the sensors it reads in stamp order (core/stamp_sync.h: each waits up to ~sync_slop of
// stamp time for the other sensors' older ones), feeds them to the windowed feature registry
// (core/features.h) and publishes the observation of each publish_on reading. A sensor that no
// selected feature uses (core::neededSensors) is not subscribed to, and no reading waits for it;
// a publish_on sensor that no feature uses is subscribed to for its stamps only.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <boost/make_shared.hpp>
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/TransformStamped.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/Range.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <topo_em/Observation.h>

#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/stamp_sync.h"
#include "topo_em/ros/conversions.h"
#include "topo_em/ros/diagnostics_timer.h"
#include "topo_em/ros/params.h"

namespace topo_em {

class FeaturesNodelet : public nodelet::Nodelet {
 public:
  // Unloaded while data flows (every shutdown): a subscriber or timer callback still running
  // would use tf_buffer_, observation_pub_ or diagnostics_, which are destroyed before the
  // subscribers and timers are. shutdown() and stop() wait for such a callback to return.
  ~FeaturesNodelet() override {
    for (Sensor& s : sensors_) s.sub.shutdown();
    timer_.stop();
    sync_timer_.stop();
    diagnostics_timer_.stop();
  }

 private:
  // One configured sensor and its ROS-side state.
  struct Sensor {
    SensorInput input;
    core::LaserFreeAreaCalculator laser;
    core::SonarFreeAreaCalculator sonar;
    std::map<std::string, std::size_t> transducer_by_frame;  // Range: frame_id -> transducer
    core::RangeSweepAssembler sweeps{0};  // Range: messages -> ring readings
    ros::Subscriber sub;
    std::size_t geometry_errors = 0, unknown_frames = 0, empty_clouds = 0, malformed_clouds = 0, tf_failures = 0;
    std::size_t non_finite_points = 0, points_outside_cones = 0;
    std::size_t shapeless_scans = 0;  // usable scans without polygon area (LaserFreeArea::shape_defined)
    ros::Time last_arrival;  // ROS time of its last message (zero: none yet); liveness for /diagnostics
  };

  void onInit() override {
    try {
      start();
    } catch (const std::exception& e) {  // a ROS call refusing a value (a Duration out of range)
      NODELET_FATAL("%s; the features nodelet does not start", e.what());
      for (Sensor& s : sensors_) s.sub.shutdown();
      timer_.stop();
      sync_timer_.stop();
      diagnostics_timer_.stop();
      std::lock_guard<std::mutex> lock(mutex_);
      extractor_.reset();
    }
  }

  void start() {
    ros::NodeHandle& nh = getNodeHandle();
    ros::NodeHandle& pnh = getPrivateNodeHandle();
    std::string error;
    FeaturesConfig config;
    if (!readParams(RosParamSource(pnh), &config, &error)) {
      NODELET_FATAL("%s; the features nodelet does not start", error.c_str());
      return;
    }
    extractor_ = std::make_unique<core::FeatureExtractor>(config.extractor);
    if (!extractor_->ok()) {
      NODELET_FATAL("bad feature configuration: %s; the features nodelet does not start", extractor_->error().c_str());
      extractor_.reset();
      return;
    }
    base_frame_ = config.base_frame;
    publish_on_ = config.publish_on;
    publish_on_timer_ = config.publish_rate > 0.0;  // the timer replaces per-message publication
    decimator_ = core::StampDecimator(config.min_publish_interval);
    // Only the sensors a selected feature uses, and publish_on (it makes the observations), are
    // read; the stamp-order buffer is over those alone, so a scan never waits for the others.
    needed_ = core::neededSensors(config.extractor, publish_on_timer_ ? "" : publish_on_);
    sync_ = std::make_unique<core::StampSync>(config.sync, needed_.count(), needed_.publish_slot);
    const auto bounds = extractor_->featureBounds();
    features_ = FeatureSet{extractor_->featureNames(), extractor_->featureUnits(), bounds.first, bounds.second};

    tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_, nh);
    observation_pub_ = nh.advertise<Observation>("observation", 100);

    // TCP_NODELAY: without it the publisher's Nagle algorithm may hold a small message (a sonar
    // ring's cloud, a Range) until the receiver's delayed ACK, ~40 ms: reordered topics, late data.
    const ros::TransportHints hints = ros::TransportHints().tcpNoDelay();
    sensors_.resize(config.sources.size());
    for (std::size_t k = 0; k < config.sources.size(); ++k) {
      Sensor& s = sensors_[k];
      s.input = config.sources[k];
      s.laser = core::LaserFreeAreaCalculator(s.input.laser);
      s.sonar = core::SonarFreeAreaCalculator(s.input.sonar);
      const std::size_t n = s.input.sonar.transducers.size();
      for (std::size_t t = 0; t < n; ++t) s.transducer_by_frame[s.input.transducer_frames[t]] = t;
      s.sweeps = core::RangeSweepAssembler(n);
      const std::string& topic = s.input.topic;
      if (!needed_.needed(k)) {
        NODELET_INFO("sensor '%s' (%s) on %s: no selected feature uses it, not subscribed", s.input.name.c_str(),
                     toString(s.input.type), nh.resolveName(topic).c_str());
        continue;
      }
      switch (s.input.type) {
        case SensorInput::kLaserScan:
          s.sub = nh.subscribe<sensor_msgs::LaserScan>(
              topic, 50, [this, k](const sensor_msgs::LaserScan::ConstPtr& m) { onLaser(k, *m); },
              ros::VoidConstPtr(), hints);
          break;
        case SensorInput::kSonarRange:
          s.sub = nh.subscribe<sensor_msgs::Range>(
              topic, 200, [this, k](const sensor_msgs::Range::ConstPtr& m) { onRange(k, *m); },
              ros::VoidConstPtr(), hints);
          break;
        case SensorInput::kSonarPointCloud:
          s.sub = nh.subscribe<sensor_msgs::PointCloud>(
              topic, 50, [this, k](const sensor_msgs::PointCloud::ConstPtr& m) { onCloud(k, *m); },
              ros::VoidConstPtr(), hints);
          break;
        case SensorInput::kSonarPointCloud2:
          s.sub = nh.subscribe<sensor_msgs::PointCloud2>(
              topic, 50, [this, k](const sensor_msgs::PointCloud2::ConstPtr& m) { onCloud2(k, *m); },
              ros::VoidConstPtr(), hints);
          break;
      }
      if (needed_.use[k] == core::SensorUse::kTrigger)
        NODELET_INFO("sensor '%s' (%s) on %s: no selected feature uses it; subscribed for publish_on only (its "
                     "stamps: no free area computed)", s.input.name.c_str(), toString(s.input.type),
                     nh.resolveName(topic).c_str());
      else
        NODELET_INFO("sensor '%s' (%s) on %s", s.input.name.c_str(), toString(s.input.type), nh.resolveName(topic).c_str());
    }
    if (config.publish_rate > 0.0)
      timer_ = nh.createTimer(ros::Duration(1.0 / config.publish_rate),
                              [this](const ros::TimerEvent& e) { publishOnTimer(e.current_expected); });
    // Wall time: the wall half of the slop, and what waits when every sensor stopped (bag ended).
    sync_timer_ = nh.createWallTimer(ros::WallDuration(std::clamp(std::min(0.2 * config.sync.slop,
                                                                           0.2 * config.sync.wall_timeout), 0.005, 1.0)),
                                     [this](const ros::WallTimerEvent&) { pollSync(); });
    if (needed_.count() > 1)
      NODELET_INFO("readings wait up to %.3f s of stamp time for the other sensors' older ones (sync_slop), "
                   "%.3f s of wall time at most (sync_timeout)", config.sync.slop, config.sync.wall_timeout);
    else
      NODELET_INFO("one sensor read: its readings wait for nothing (sync_slop does not apply)");

    diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
    diagnostics_->setHardwareID("none");
    diagnostics_->add("features", this, &FeaturesNodelet::diagnose);
    diagnostics_timer_ = startDiagnosticsTimer(nh, diagnostics_.get(), getName());
    started_ = ros::WallTime::now();
  }

  void onLaser(std::size_t k, const sensor_msgs::LaserScan& msg) {
    try {
      if (trigger(k)) {  // its stamp only: no free area
        addStamp(k, msg.header.stamp);
        return;
      }
      std::lock_guard<std::mutex> lock(mutex_);
      Sensor& s = sensors_[k];
      core::ScanGeometryStatus geometry;
      const core::LaserFreeArea reading = laserReading(s.laser, msg, &geometry);
      if (geometry != core::ScanGeometryStatus::kOk && geometry != core::ScanGeometryStatus::kNegativeIncrement) {
        ++s.geometry_errors;
        NODELET_WARN_THROTTLE(5.0, "%s: scan rejected (%s: %zu beams, angles %.4f..%.4f step %.6f) [%zu so far]",
                              s.input.name.c_str(), core::toString(geometry), msg.ranges.size(), msg.angle_min,
                              msg.angle_max, msg.angle_increment, s.geometry_errors);
      }
      if (reading.usable && !reading.shape_defined) {
        ++s.shapeless_scans;
        NODELET_WARN_THROTTLE(10.0, "%s: the scan's free polygon has no area (every end point at the sensor or on "
                              "one line through it): no elongation / centroid_distance from it [%zu so far]",
                              s.input.name.c_str(), s.shapeless_scans);
      }
      add(k, msg.header.stamp, reading);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "LaserScan callback: %s", e.what());
    }
  }

  void onRange(std::size_t k, const sensor_msgs::Range& msg) {
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      Sensor& s = sensors_[k];
      const auto it = s.transducer_by_frame.find(msg.header.frame_id);
      if (it == s.transducer_by_frame.end()) {
        ++s.unknown_frames;
        NODELET_WARN_THROTTLE(10.0, "%s: Range from unknown frame '%s' ignored (configure it in transducers) [%zu]",
                              s.input.name.c_str(), msg.header.frame_id.c_str(), s.unknown_frames);
        return;
      }
      sweeps_done_.clear();  // a ring reading is one sweep of the transducers' Range messages
      s.sweeps.add(it->second, msg.header.stamp.toSec(), msg.range, msg.max_range, &sweeps_done_);
      for (const core::RangeSweep& sweep : sweeps_done_)
        add(k, toRosTime(sweep.stamp), trigger(k) ? core::FreeAreaReading() : s.sonar.compute(sweep.ranges));
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "Range callback: %s", e.what());
    }
  }

  // Points of a cloud in the base frame; false (counted) when tf has no transform yet.
  bool toBase(Sensor& s, const std_msgs::Header& header, std::vector<core::Point2>* points) {
    std::string error;
    if (cloudToBase(*tf_buffer_, base_frame_, header, points, &error)) return true;
    ++s.tf_failures;
    NODELET_WARN_THROTTLE(5.0, "%s: no transform %s <- %s at %.3f (%s): reading dropped [%zu]", s.input.name.c_str(),
                          base_frame_.c_str(), header.frame_id.c_str(), header.stamp.toSec(), error.c_str(),
                          s.tf_failures);
    return false;
  }

  void onCloud(std::size_t k, const sensor_msgs::PointCloud& msg) {
    try {
      if (trigger(k)) {  // its stamp only: the points are not converted
        addStamp(k, msg.header.stamp);
        return;
      }
      std::vector<core::Point2> points = toPoints(msg);
      onPoints(k, msg.header, &points, false);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "PointCloud callback: %s", e.what());
    }
  }

  void onCloud2(std::size_t k, const sensor_msgs::PointCloud2& msg) {
    try {
      if (trigger(k)) {  // its stamp only: the points are not converted
        addStamp(k, msg.header.stamp);
        return;
      }
      bool malformed = false;
      std::vector<core::Point2> points = toPoints(msg, &malformed);
      onPoints(k, msg.header, &points, malformed);
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "PointCloud2 callback: %s", e.what());
    }
  }

  // A malformed cloud, like an empty one, is a reading without echoes: the sensor's features
  // go missing rather than keep values from before.
  void onPoints(std::size_t k, const std_msgs::Header& header, std::vector<core::Point2>* points, bool malformed) {
    std::lock_guard<std::mutex> lock(mutex_);
    Sensor& s = sensors_[k];
    if (malformed) {
      ++s.malformed_clouds;
      NODELET_WARN_THROTTLE(10.0, "%s: PointCloud2 layout unusable (x/y not FLOAT32/FLOAT64 inside point_step, or "
                            "data size not row_step * height): no reading [%zu]", s.input.name.c_str(),
                            s.malformed_clouds);
    } else if (points->empty()) {
      ++s.empty_clouds;
      NODELET_WARN_THROTTLE(10.0, "%s: sonar cloud with no points: no reading [%zu]", s.input.name.c_str(), s.empty_clouds);
    }
    if (!toBase(s, header, points)) return;
    const core::SonarAssignment echoes = s.sonar.assignEchoes(*points);
    s.non_finite_points += echoes.non_finite;
    s.points_outside_cones += echoes.outside_cones;
    if (echoes.by_index && echoes.outside_cones > 0)
      NODELET_WARN_THROTTLE(10.0, "%s: echo point outside its transducer's cone (ring order, yaws or frame wrong?) [%zu]",
                            s.input.name.c_str(), s.points_outside_cones);
    add(k, header.stamp, s.sonar.compute(echoes.ranges));
  }

  // A sensor read for its stamps only (publish_on, no feature of its own): no reading computed.
  bool trigger(std::size_t k) const { return needed_.use[k] == core::SensorUse::kTrigger; }

  void addStamp(std::size_t k, const ros::Time& stamp) {
    std::lock_guard<std::mutex> lock(mutex_);
    add(k, stamp, core::FreeAreaReading());
  }

  static double wallNow() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

  // Caller holds mutex_. Into the stamp-order buffer (its index: the sensor's slot among the
  // needed ones); what is due goes on to the extractor.
  void add(std::size_t k, const ros::Time& stamp, const core::FreeAreaReading& reading) {
    sensors_[k].last_arrival = ros::Time::now();
    released_.clear();
    sync_->add(static_cast<std::size_t>(needed_.slot[k]), stamp.toSec(), wallNow(), reading, &released_,
               static_cast<long long>(stamp.toNSec()));
    processReleased();
  }

  void pollSync() {
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!sync_ || sync_->pending() == 0) return;
      released_.clear();
      sync_->poll(wallNow(), &released_);
      processReleased();
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "sync timer: %s", e.what());
    }
  }

  // Caller holds mutex_.
  void processReleased() {
    for (const core::StampSync::Released& r : released_) {
      ros::Time stamp;
      stamp.fromNSec(static_cast<std::uint64_t>(r.tag));
      const std::size_t k = needed_.sensor[r.sensor];  // r.sensor: the slot
      if (r.late) {
        const Sensor& s = sensors_[k];
        NODELET_WARN_THROTTLE(10.0, "%s: reading stamped %.6f arrived after newer readings were used (more than "
                              "sync_slop = %.3f s of stamp time behind the newest): it feeds later observations "
                              "only [%zu late]", s.input.name.c_str(), r.stamp, sync_->params().slop,
                              sync_->counters().late[r.sensor]);
      }
      feed(k, stamp, r.reading, r.late);
    }
    released_.clear();
  }

  // Caller holds mutex_.
  void feed(std::size_t k, const ros::Time& stamp, const core::FreeAreaReading& reading, bool late) {
    Sensor& s = sensors_[k];
    // By the sensor's configuration: a trigger's stamp only, otherwise its reading.
    const core::AddStatus status = extractor_->addMessage(k, stamp.toSec(), reading);
    switch (status) {
      case core::AddStatus::kTimeReset:
        NODELET_WARN("%s: time went back to %.3f: feature windows reset", s.input.name.c_str(), stamp.toSec());
        break;
      case core::AddStatus::kDuplicate:
      case core::AddStatus::kOutOfOrder:
      case core::AddStatus::kBadStamp:
        NODELET_WARN_THROTTLE(10.0, "%s: message ignored (%s stamp %.6f)", s.input.name.c_str(), core::toString(status),
                              stamp.toSec());
        return;
      default:
        break;
    }
    // A late reading has no Observation of its own: one with a newer stamp is out already.
    if (!late && !publish_on_timer_ && s.input.name == publish_on_ && decimator_.pass(stamp.toSec())) publish(stamp);
    // Time went back (a bag loop): the windows restarted at this stamp, and so does newest_.
    newest_ = status == core::AddStatus::kTimeReset ? stamp : std::max(newest_, stamp);
  }

  // publish_rate > 0: at the tick's time, or at the newest reading if that is later (a sensor
  // clock ahead of ROS time), so that a sensor that fell silent times out rather than repeat
  // its last values (the offline tool's OfflinePipeline::advanceClock does the same).
  void publishOnTimer(const ros::Time& tick) {
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!newest_.isZero()) publish(std::max(tick, newest_));
    } catch (const std::exception& e) {
      NODELET_ERROR_THROTTLE(5.0, "publish timer: %s", e.what());
    }
  }

  // Caller holds mutex_.
  void publish(const ros::Time& stamp) {
    const core::Observation o = extractor_->observe(stamp.toSec());
    std_msgs::Header header;
    header.stamp = stamp;
    header.frame_id = base_frame_;
    // A pointer, not a value: the nodelets in this manager then get this very message. Published
    // by value, roscpp serialises it, deserialises a copy per in-process subscription and wakes
    // its PollManager thread (a pipe write) each time: 10 % of the pipeline's CPU offline.
    observation_pub_.publish(boost::make_shared<const Observation>(toObservationMsg(header, features_, o.values)));
    ++published_;
    if (o.allMissing()) ++published_all_missing_;
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!extractor_) {
      status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, "not started: bad configuration");
      return;
    }
    const core::Observation o = extractor_->observe(newest_.toSec());
    const core::ExtractorCounters& c = extractor_->counters();
    const double elapsed = std::max(1e-9, (ros::WallTime::now() - started_).toSec());
    bool all_ok = true;
    for (std::size_t k = 0; k < sensors_.size(); ++k) {
      const Sensor& s = sensors_[k];
      const int idx = extractor_->sensorIndex(s.input.name);
      if (idx < 0) continue;
      const core::SensorCounters& sc = c.sensors[static_cast<std::size_t>(idx)];
      const std::string p = s.input.name + ": ";
      if (!needed_.needed(k)) {  // never subscribed: not silent, not timed out
        status.add(p + "status", "not used (no selected feature uses it: not subscribed)");
        continue;
      }
      // Silent by ROS time since its last message: the windows' own clock (the newest stamp)
      // stops with the sensor when no other one is read, so they alone would say "ok".
      const double silent_for = s.last_arrival.isZero() ? 0.0 : (ros::Time::now() - s.last_arrival).toSec();
      const bool silent = silent_for > extractor_->params().sensors[static_cast<std::size_t>(idx)].timeout;
      all_ok = all_ok && !silent && o.sensor_status[static_cast<std::size_t>(idx)] == core::SensorStatus::kOk;
      char silence[64];
      std::snprintf(silence, sizeof silence, "silent (no message for %.1f s)", silent_for);
      status.add(p + "status", silent ? silence : core::toString(o.sensor_status[static_cast<std::size_t>(idx)]));
      status.add(p + "messages", sc.messages);
      status.add(p + "input rate [Hz, wall]", static_cast<double>(sc.messages) / elapsed);
      const std::size_t slot = static_cast<std::size_t>(needed_.slot[k]);
      if (trigger(k)) {  // its stamps only: no reading to count anything in
        status.add(p + "use", "publish_on only (no selected feature uses it): stamps, no free area");
        status.add(p + "duplicate stamps", sc.duplicate);
        status.add(p + "out-of-order stamps", sc.out_of_order);
        status.add(p + "time resets", sc.time_resets);
        status.add(p + "late readings (past sync_slop)", sync_->counters().late[slot]);
        continue;
      }
      status.add(p + "unusable readings", sc.unusable);
      if (s.input.kind == core::SensorKind::kLaser) status.add(p + "scans whose free polygon has no area", sc.shape_undefined);
      status.add(p + "duplicate stamps", sc.duplicate);
      status.add(p + "out-of-order stamps", sc.out_of_order);
      status.add(p + "time resets", sc.time_resets);
      status.add(p + "NaN readings", sc.ranges.nan);
      status.add(p + "+Inf readings", sc.ranges.pos_inf);
      status.add(p + "-Inf readings", sc.ranges.neg_inf);
      status.add(p + "below range_min", sc.ranges.below_min);
      status.add(p + "above range_max", sc.ranges.above_max);
      status.add(p + "bad scan geometry", s.geometry_errors);
      status.add(p + "unknown frame ids", s.unknown_frames);
      status.add(p + "empty clouds", s.empty_clouds);
      status.add(p + "malformed clouds", s.malformed_clouds);
      status.add(p + "non-finite points", s.non_finite_points);
      status.add(p + "points outside their cone", s.points_outside_cones);
      status.add(p + "tf failures", s.tf_failures);
      status.add(p + "late readings (past sync_slop)", sync_->counters().late[slot]);
    }
    status.add("readings waiting for the other sensors", sync_->pending());
    status.add("readings released by sync_timeout", sync_->counters().released_by_wall_timeout);
    status.add("observations published", published_);
    status.add("observations with every feature missing", published_all_missing_);
    status.summary(all_ok ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN,
                   all_ok ? "all sensors reporting" : "some features missing (see sensor status)");
  }

  std::mutex mutex_;
  std::unique_ptr<core::FeatureExtractor> extractor_;
  std::vector<Sensor> sensors_;
  core::NeededSensors needed_;  // which of sensors_ are read, and their StampSync slots
  std::vector<core::RangeSweep> sweeps_done_;  // onRange's scratch (caller holds mutex_)
  FeatureSet features_;
  std::string base_frame_, publish_on_;
  bool publish_on_timer_ = false;
  core::StampDecimator decimator_;  // caller of pass() holds mutex_
  std::unique_ptr<core::StampSync> sync_;           // caller holds mutex_
  std::vector<core::StampSync::Released> released_;  // add()'s and pollSync()'s scratch (mutex_)
  ros::Time newest_;
  std::unique_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::Publisher observation_pub_;
  ros::Timer timer_;
  ros::WallTimer sync_timer_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::WallTimer diagnostics_timer_;
  ros::WallTime started_;
  std::size_t published_ = 0, published_all_missing_ = 0;
};

}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::FeaturesNodelet, nodelet::Nodelet)

// `rosrun topo_em offline`: the features -> mapper -> localizer pipeline of the nodelets, run
// as fast as the CPU allows on a rosbag or a CARMEN log, without a ROS master. This file only
// parses the command line, turns bag messages into per-reading free areas (as the features
// nodelet does) and writes files; the pipeline itself is tools/offline_pipeline.h.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/Range.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>

#include <topo_em/PlaceLabel.h>

#include "topo_em/core/em_kernels.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/stamp_sync.h"
#include "topo_em/io/carmen_file.h"
#include "topo_em/io/map_file.h"
#include "topo_em/ros/conversions.h"
#include "topo_em/tools/metrics.h"
#include "topo_em/tools/offline_pipeline.h"

namespace topo_em {
namespace tools {
namespace {

const char* const kUsage = R"(usage: rosrun topo_em offline (--bag FILE | --carmen FILE) [options]

Runs the features -> mapper -> localizer pipeline of the topo_em nodelets (same core code,
same parameters) on a recording, without a ROS master, as fast as the CPU allows.

input (exactly one):
  --bag FILE               rosbag; sensor topics as in the features parameters (relative names
                           resolve to /name), one observation per message of publish_on
  --carmen FILE            CARMEN log, plain or .gz; one observation per front-laser scan
                           (FLASER, else ROBOTLASER1), index = 0-based order of those scans
parameters (without any, the nodelets' defaults: the shipped launch/config/*.yaml's, with
a SICK LMS 2xx laser, 80 m, 180 degrees, under a 20 m place cap; --bag needs the sensors of
a features file):
  --params FILE            YAML with the sections features:, mapper:, localizer:, each holding
                           that nodelet's private parameters (keys of launch/config/*.yaml)
  --features-params FILE   a features nodelet file (e.g. launch/config/features.yaml): replaces
  --mapper-params FILE     the section; likewise for the mapper and the localizer
  --localizer-params FILE
  --features A,B,...       the features to compute (overrides features/features); default:
                           the features file's (--carmen: its laser's), else the shipped
                           laser_range_std,laser_capped_ratio,laser_centroid_distance
  --carmen-window N        --carmen: statistics window in scans (default 5)
  --carmen-min-count N     --carmen: usable scans a window needs (default 3)
  --remap FROM:=TO         --bag: topic remapping, repeatable (e.g. --remap scan:=/base_scan)
  --label-topic TOPIC      --bag: topo_em/PlaceLabel topic (default place_label)
  --pose-topic TOPIC       --bag: nav_msgs/Odometry, geometry_msgs/PoseStamped or
                           PoseWithCovarianceStamped poses for --trajectory-out / --plot
  --static-tf P,C[,X,Y,Z,YAW]  --bag: a static transform parent P -> child C (m, rad; default
                           identity), repeatable: for a bag recorded without one, e.g. RosAria's
                           --static-tf base_link,sonar_frame (launch/robots/pioneer3*_rosaria.launch)
  --viterbi                states from the Viterbi path (default: the localizer's forward filter)
  --refit-growth F         of the mapper's due re-fits, run those at which the observations
                           since the last re-fit are >= F x the store (or the last is
                           refit_max_interval old); default: the mapper parameters' refit_growth
                           (0.25), so a mapper file gives the nodelet's schedule; 0 = every one
  --no-final-refit         no searched re-fit after the last observation: the map is the last
                           scheduled re-fit's, what the mapper nodelet holds at the end
  --map-in FILE            localisation only: no mapping; the localizer runs on this saved map
                           (a --map-out file of an earlier run, same features), as the localizer
                           nodelet does with its map_file
outputs:
  --map-out FILE           the final TopoMap (the map file format of the mapper and localizer)
  --states-out FILE        CSV index,stamp,state_id,posterior, one row per observation
  --features-out FILE      CSV index,stamp,<feature names>, one row per observation (empty = missing)
  --trajectory-out FILE    CSV index,stamp,x,y,state_id,label, one row per observation
  --labels FILE            CSV with columns scan_index,label (--carmen: scan index; --bag:
                           observation index; without it a bag's label topic is used): prints
                           ARI, NMI, purity and the confusion table
  --plot FILE.png          trajectory coloured by state (and by label) and the state graph
                           (runs plot_states.py with /usr/bin/python3)
  --no-progress            no progress bar (it is drawn on stderr only when that is a terminal)
  -h, --help
exit status: 0 done, 1 the run failed (message on stderr), 2 bad command line or parameters,
             3 --bag is unindexed or cut off (a .bag.active, a crash): run `rosbag reindex FILE`.
)";

struct Options {
  std::string bag, carmen;
  std::string params, features_params, mapper_params, localizer_params;
  std::vector<std::string> features;
  CarmenOptions carmen_options;
  std::map<std::string, std::string> remap;
  std::string label_topic = "place_label";
  std::string pose_topic;
  bool viterbi = false;
  std::optional<double> refit_growth;  // --refit-growth; unset: the mapper parameters'
  bool final_refit = true;
  std::vector<geometry_msgs::TransformStamped> static_tfs;  // --static-tf
  std::string map_in, map_out, states_out, features_out, trajectory_out, labels, plot;
  bool progress = true;
};

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

bool parseCommandLine(int argc, char** argv, Options* o, std::string* error) {
  auto value = [&](int& i, std::string* out) {
    if (i + 1 >= argc) {
      *error = std::string(argv[i]) + " needs a value";
      return false;
    }
    *out = argv[++i];
    return true;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    std::string v;
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (a == "--bag") {
      if (!value(i, &o->bag)) return false;
    } else if (a == "--carmen") {
      if (!value(i, &o->carmen)) return false;
    } else if (a == "--params") {
      if (!value(i, &o->params)) return false;
    } else if (a == "--features-params") {
      if (!value(i, &o->features_params)) return false;
    } else if (a == "--mapper-params") {
      if (!value(i, &o->mapper_params)) return false;
    } else if (a == "--localizer-params") {
      if (!value(i, &o->localizer_params)) return false;
    } else if (a == "--features") {
      if (!value(i, &v)) return false;
      o->features = splitList(v);
    } else if (a == "--carmen-window" || a == "--carmen-min-count") {
      if (!value(i, &v)) return false;
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !(x > 0.0) || x > 1e6 ||
          (a == "--carmen-min-count" && x != std::floor(x))) {
        *error = a + " needs a positive number" + (a == "--carmen-min-count" ? " (an integer)" : "") + ", not " + v;
        return false;
      }
      if (a == "--carmen-window") o->carmen_options.window_scans = x;
      else o->carmen_options.min_count = static_cast<int>(x);
    } else if (a == "--remap") {
      if (!value(i, &v)) return false;
      const std::size_t sep = v.find(":=");
      if (sep == std::string::npos || sep == 0 || sep + 2 >= v.size()) {
        *error = "--remap needs FROM:=TO, not " + v;
        return false;
      }
      o->remap[v.substr(0, sep)] = v.substr(sep + 2);
    } else if (a == "--label-topic") {
      if (!value(i, &o->label_topic)) return false;
    } else if (a == "--pose-topic") {
      if (!value(i, &o->pose_topic)) return false;
    } else if (a == "--static-tf") {
      if (!value(i, &v)) return false;
      const std::vector<std::string> f = splitList(v);
      std::vector<double> x;
      for (std::size_t k = 2; k < f.size(); ++k) {
        char* end = nullptr;
        x.push_back(std::strtod(f[k].c_str(), &end));
        if (end == f[k].c_str() || *end != '\0' || !std::isfinite(x.back())) x.back() = std::nan("");
      }
      if ((f.size() != 2 && f.size() != 6) || f[0] == f[1] || std::any_of(x.begin(), x.end(), [](double d) { return std::isnan(d); })) {
        *error = "--static-tf needs PARENT,CHILD or PARENT,CHILD,X,Y,Z,YAW (finite numbers), not " + v;
        return false;
      }
      geometry_msgs::TransformStamped t;
      t.header.frame_id = f[0];
      t.child_frame_id = f[1];
      if (x.size() == 4) {
        t.transform.translation.x = x[0];
        t.transform.translation.y = x[1];
        t.transform.translation.z = x[2];
        t.transform.rotation.z = std::sin(0.5 * x[3]);
        t.transform.rotation.w = std::cos(0.5 * x[3]);
      } else {
        t.transform.rotation.w = 1.0;
      }
      o->static_tfs.push_back(t);
    } else if (a == "--viterbi") {
      o->viterbi = true;
    } else if (a == "--refit-growth") {
      if (!value(i, &v)) return false;
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !(x >= 0.0) || !std::isfinite(x)) {
        *error = "--refit-growth needs a finite number >= 0, not " + v;
        return false;
      }
      o->refit_growth = x;
    } else if (a == "--no-final-refit") {
      o->final_refit = false;
    } else if (a == "--map-in") {
      if (!value(i, &o->map_in)) return false;
    } else if (a == "--map-out") {
      if (!value(i, &o->map_out)) return false;
    } else if (a == "--states-out") {
      if (!value(i, &o->states_out)) return false;
    } else if (a == "--features-out") {
      if (!value(i, &o->features_out)) return false;
    } else if (a == "--trajectory-out") {
      if (!value(i, &o->trajectory_out)) return false;
    } else if (a == "--labels") {
      if (!value(i, &o->labels)) return false;
    } else if (a == "--plot") {
      if (!value(i, &o->plot)) return false;
    } else if (a == "--no-progress") {
      o->progress = false;
    } else {
      *error = "unknown argument " + a + " (see --help)";
      return false;
    }
  }
  if (o->bag.empty() == o->carmen.empty()) {
    *error = "give exactly one of --bag FILE and --carmen FILE (see --help)";
    return false;
  }
  return true;
}

// A one-line bar on stderr, drawn only when stderr is a terminal.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled && isatty(STDERR_FILENO)) {}
  ~ProgressBar() { done(); }
  void update(const char* phase, std::size_t done, std::size_t total) {
    if (!enabled_ || total == 0) return;
    const int percent = static_cast<int>(100.0 * static_cast<double>(std::min(done, total)) / static_cast<double>(total));
    if (percent == last_percent_ && phase == last_phase_) return;
    last_percent_ = percent;
    last_phase_ = phase;
    const int width = 30, filled = percent * width / 100;
    std::fprintf(stderr, "\r%-10s [%s%s] %3d%% %zu/%zu", phase, std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), '.').c_str(), percent, done, total);
    std::fflush(stderr);
    drawn_ = true;
  }
  void done() {
    if (drawn_) std::fprintf(stderr, "\r%70s\r", "");
    drawn_ = false;
  }

 private:
  bool enabled_;
  bool drawn_ = false;
  int last_percent_ = -1;
  const char* last_phase_ = nullptr;
};

struct Pose2 {
  double x = 0.0, y = 0.0;
  bool valid = false;
};

// What the run produced per observation besides the pipeline's own record.
struct RunData {
  std::vector<double> stamps;       // for the outputs [s] (CARMEN: the scan's real timestamp)
  std::vector<Pose2> poses;
  std::vector<std::string> labels;  // "" = unlabelled
  double map_stamp = 0.0;
  bool map_stamp_set = false;
  bool bag_needs_reindex = false;   // the bag could not be opened for want of an index (exit 3)
};

// ---------------------------------------------------------------------------------------------
// Bags

std::string resolveTopic(const std::string& topic, const std::map<std::string, std::string>& remap) {
  const auto it = remap.find(topic);
  std::string t = it != remap.end() ? it->second : topic;
  if (t.empty() || t[0] != '/') t = "/" + t;
  // A remap given with the absolute name also applies.
  const auto abs = remap.find(t);
  if (abs != remap.end()) t = abs->second[0] == '/' ? abs->second : "/" + abs->second;
  return t;
}

// Opens `path` for reading. rosbag's C++ API cannot rebuild a missing index in memory (only
// `rosbag reindex`, which rewrites the file, can), so a bag whose recording never closed (a crash
// or power-off: unindexed, often still named .bag.active) or that was cut short (its index at the
// end is gone) is refused with a one-line message naming the command that recovers it, and
// *needs_reindex set.
bool openBag(const std::string& path, rosbag::Bag* bag, bool* needs_reindex, std::string* error) {
  *needs_reindex = false;
  std::string rosbag_error;
  try {
    bag->open(path, rosbag::bagmode::Read);
    return true;
  } catch (const std::exception& e) {  // rosbag::BagUnindexedException ("Bag unindexed"), BagIOException, ...
    rosbag_error = e.what();
  }
  // Only a file that starts like a bag is worth reindexing; anything else keeps rosbag's reason.
  static const std::string kMagic = "#ROSBAG V2.0\n";
  std::ifstream in(path, std::ios::binary);
  std::string head(kMagic.size(), '\0');
  if (!in || !in.read(&head[0], static_cast<std::streamsize>(head.size())) || head != kMagic) {
    *error = "cannot open bag " + path + ": " + rosbag_error;
    return false;
  }
  *needs_reindex = true;
  const std::string active = ".active";
  const bool is_active = path.size() > active.size() && path.compare(path.size() - active.size(), active.size(), active) == 0;
  const std::string then = is_active ? ", then give " + path + " again (or rename it to " +
                                           path.substr(0, path.size() - active.size()) + ")"
                                     : " and run again";
  *error = "bag " + path + " has no usable index (" + rosbag_error + "): a recording cut off by a crash or power-off? " +
           "Run `rosbag reindex " + path + "` (it rewrites the file in place and keeps a .orig copy)" + then;
  return false;
}

struct BagSensor {
  SensorSource source;
  core::LaserFreeAreaCalculator laser;
  core::SonarFreeAreaCalculator sonar;
  std::map<std::string, std::size_t> transducer_by_frame;
  std::unique_ptr<RangeSweepAssembler> sweeps;
  std::size_t geometry_errors = 0, unknown_frames = 0, empty_clouds = 0, tf_failures = 0, wrong_type = 0;
};

bool runBag(const Options& opt, OfflinePipeline* pipeline, RunData* data, ProgressBar* bar, std::string* error) {
  const PipelineConfig& config = pipeline->config();
  if (!config.has_features_section) {
    *error = "--bag needs the features parameters (sensors and topics): give --params or --features-params";
    return false;
  }
  rosbag::Bag bag;
  if (!openBag(opt.bag, &bag, &data->bag_needs_reindex, error)) return false;
  std::vector<BagSensor> sensors(config.features.sources.size());
  const core::NeededSensors& needed = pipeline->neededSensors();
  std::map<std::string, std::size_t> sensor_by_topic;
  std::vector<std::string> topics;
  for (std::size_t k = 0; k < sensors.size(); ++k) {
    BagSensor& s = sensors[k];
    s.source = config.features.sources[k];
    s.laser = core::LaserFreeAreaCalculator(s.source.laser);
    s.sonar = core::SonarFreeAreaCalculator(s.source.sonar);
    for (std::size_t t = 0; t < s.source.transducer_frames.size(); ++t) s.transducer_by_frame[s.source.transducer_frames[t]] = t;
    s.sweeps = std::make_unique<RangeSweepAssembler>(s.source.sonar.transducers.size());
    const std::string topic = resolveTopic(s.source.topic, opt.remap);
    if (sensor_by_topic.count(topic)) {
      *error = "sensors " + sensors[sensor_by_topic[topic]].source.name + " and " + s.source.name + " share the topic " + topic;
      return false;
    }
    sensor_by_topic[topic] = k;
    // The features nodelet's rule (core::neededSensors): a sensor no selected feature uses is not
    // read (its messages are not even deserialised); publish_on without features, its stamps only.
    const core::SensorUse use = needed.use[k];
    if (use == core::SensorUse::kUnused) {
      std::cout << "sensor: " << s.source.name << " (" << toString(s.source.type) << ") on " << topic
                << ": no selected feature uses it, not read\n";
      continue;
    }
    topics.push_back(topic);
    std::cout << "sensor: " << s.source.name << " (" << toString(s.source.type) << ") on " << topic
              << (use == core::SensorUse::kTrigger ? ": publish_on only (no selected feature uses it): its stamps" : "")
              << "\n";
  }
  const std::string label_topic = resolveTopic(opt.label_topic, opt.remap);
  const std::string pose_topic = opt.pose_topic.empty() ? "" : resolveTopic(opt.pose_topic, opt.remap);
  topics.push_back(label_topic);
  if (!pose_topic.empty()) topics.push_back(pose_topic);
  topics.push_back("/tf");
  topics.push_back("/tf_static");

  // Only the transforms of sonar clouds outside base_frame are looked up; the bag's whole
  // history is kept, so a lookup at a cloud's stamp finds what tf2_ros would have buffered.
  tf2::BufferCore tf(ros::Duration(std::numeric_limits<int>::max() / 2));
  for (const geometry_msgs::TransformStamped& t : opt.static_tfs) tf.setTransform(t, "--static-tf", true);
  std::vector<std::pair<double, std::string>> labels;
  std::vector<std::pair<double, Pose2>> poses;
  std::size_t label_type_errors = 0, pose_type_errors = 0;

  // The features nodelet's stamp-order buffer (core/stamp_sync.h), with the bag's order and
  // record times as the arrivals and no wall bound: rosbag's order at equal stamps is its view's (arbitrary),
  // the buffer's is the nodelet's, so the observations are the live ones.
  // Over the needed sensors only, as the nodelet's (indices: their slots).
  core::StampSync::Params sync_params = config.features.sync;
  sync_params.wall_timeout = 0.0;
  core::StampSync sync(sync_params, needed.count(), needed.publish_slot);
  std::vector<core::StampSync::Released> released;
  std::size_t late = 0;
  double bag_time = 0.0;  // the message's record time: its arrival, as rosbag play replays it
  auto feed = [&](std::size_t k, double stamp, const core::FreeAreaReading& reading) {
    released.clear();
    sync.add(static_cast<std::size_t>(needed.slot[k]), stamp, bag_time, reading, &released);
    for (const core::StampSync::Released& r : released) {
      late += r.late ? 1 : 0;
      pipeline->addReading(needed.sensor[r.sensor], r.stamp, r.reading, !r.late);
    }
  };

  rosbag::View view(bag, rosbag::TopicQuery(topics));
  const std::size_t total = view.size();
  std::size_t done = 0;
  std::vector<core::Point2> points;
  std::vector<RangeSweep> finished;
  for (const rosbag::MessageInstance& m : view) {
    ++done;
    if (done % 256 == 0) bar->update("reading", done, total);
    const std::string& topic = m.getTopic();
    pipeline->advanceClock(m.getTime().toSec());
    bag_time = m.getTime().toSec();
    if (topic == "/tf" || topic == "/tf_static") {
      const auto msg = m.instantiate<tf2_msgs::TFMessage>();
      if (!msg) continue;
      for (const auto& t : msg->transforms) {
        try {
          tf.setTransform(t, "bag", topic == "/tf_static");
        } catch (const std::exception&) {
          // A malformed transform is skipped; a lookup that needed it is counted as a tf failure.
        }
      }
      continue;
    }
    if (topic == label_topic) {
      const auto msg = m.instantiate<topo_em::PlaceLabel>();
      if (msg) labels.emplace_back(msg->header.stamp.toSec(), msg->label);
      else ++label_type_errors;
      continue;
    }
    if (!pose_topic.empty() && topic == pose_topic) {
      Pose2 p;
      double stamp = 0.0;
      if (const auto odom = m.instantiate<nav_msgs::Odometry>()) {
        p = {odom->pose.pose.position.x, odom->pose.pose.position.y, true};
        stamp = odom->header.stamp.toSec();
      } else if (const auto ps = m.instantiate<geometry_msgs::PoseStamped>()) {
        p = {ps->pose.position.x, ps->pose.position.y, true};
        stamp = ps->header.stamp.toSec();
      } else if (const auto pc = m.instantiate<geometry_msgs::PoseWithCovarianceStamped>()) {
        p = {pc->pose.pose.position.x, pc->pose.pose.position.y, true};
        stamp = pc->header.stamp.toSec();
      } else {
        ++pose_type_errors;
        continue;
      }
      if (std::isfinite(p.x) && std::isfinite(p.y)) poses.emplace_back(stamp, p);
      continue;
    }
    const auto it = sensor_by_topic.find(topic);
    if (it == sensor_by_topic.end()) continue;
    const std::size_t k = it->second;
    BagSensor& s = sensors[k];
    const bool trigger = needed.use[k] == core::SensorUse::kTrigger;  // its stamps only, as the nodelet

    // The features nodelet's callbacks, message by message.
    switch (s.source.type) {
      case SensorInputType::kLaserScan: {
        const auto msg = m.instantiate<sensor_msgs::LaserScan>();
        if (!msg) {
          ++s.wrong_type;
          break;
        }
        if (trigger) {
          feed(k, msg->header.stamp.toSec(), core::FreeAreaReading());
          break;
        }
        core::ScanGeometryStatus geometry;
        const core::LaserFreeArea reading = laserReading(s.laser, *msg, &geometry);
        if (geometry != core::ScanGeometryStatus::kOk && geometry != core::ScanGeometryStatus::kNegativeIncrement)
          ++s.geometry_errors;
        feed(k, msg->header.stamp.toSec(), reading);
        break;
      }
      case SensorInputType::kSonarRange: {
        const auto msg = m.instantiate<sensor_msgs::Range>();
        if (!msg) {
          ++s.wrong_type;
          break;
        }
        const auto t = s.transducer_by_frame.find(msg->header.frame_id);
        if (t == s.transducer_by_frame.end()) {
          ++s.unknown_frames;
          break;
        }
        finished.clear();
        s.sweeps->add(t->second, msg->header.stamp.toSec(), msg->range, msg->max_range, &finished);
        for (const RangeSweep& sweep : finished)
          feed(k, sweep.stamp, trigger ? core::FreeAreaReading() : s.sonar.compute(sweep.ranges));
        break;
      }
      case SensorInputType::kSonarPointCloud:
      case SensorInputType::kSonarPointCloud2: {
        std_msgs::Header header;
        points.clear();
        if (s.source.type == SensorInputType::kSonarPointCloud) {
          const auto msg = m.instantiate<sensor_msgs::PointCloud>();
          if (!msg) {
            ++s.wrong_type;
            break;
          }
          header = msg->header;
          if (!trigger) points = toPoints(*msg);
        } else {
          const auto msg = m.instantiate<sensor_msgs::PointCloud2>();
          if (!msg) {
            ++s.wrong_type;
            break;
          }
          header = msg->header;
          if (!trigger) points = toPoints(*msg);
        }
        if (trigger) {
          feed(k, header.stamp.toSec(), core::FreeAreaReading());
          break;
        }
        if (points.empty()) ++s.empty_clouds;
        if (!cloudToBase(tf, config.features.base_frame, header, &points, nullptr)) {
          ++s.tf_failures;  // the nodelet drops the reading too
          break;
        }
        const core::SonarAssignment echoes = s.sonar.assignEchoes(points);
        feed(k, header.stamp.toSec(), s.sonar.compute(echoes.ranges));
        break;
      }
    }
  }
  released.clear();
  sync.flush(&released);
  for (const core::StampSync::Released& r : released) pipeline->addReading(needed.sensor[r.sensor], r.stamp, r.reading, true);
  bar->update("reading", total, total);
  bar->done();
  bag.close();
  if (late > 0)
    std::fprintf(stderr, "offline: %zu readings came more than sync_slop (%.3f s) after newer ones in the bag's order: "
                 "used for later observations only, as the features nodelet does\n", late, sync_params.slop);

  const auto& obs = pipeline->observations();
  data->stamps.clear();
  for (const ObservationRecord& r : obs) data->stamps.push_back(r.stamp);
  // Labels and poses: the newest one stamped at or before each observation.
  auto byStamp = [](const auto& a, const auto& b) { return a.first < b.first; };
  std::stable_sort(labels.begin(), labels.end(), byStamp);
  std::stable_sort(poses.begin(), poses.end(), byStamp);
  data->labels.assign(obs.size(), "");
  data->poses.assign(obs.size(), Pose2());
  for (std::size_t t = 0; t < obs.size(); ++t) {
    const double stamp = obs[t].stamp;
    const auto l = std::upper_bound(labels.begin(), labels.end(), std::make_pair(stamp, std::string()),
                                    [](const auto& a, const auto& b) { return a.first < b.first; });
    if (l != labels.begin()) data->labels[t] = std::prev(l)->second;
    const auto p = std::upper_bound(poses.begin(), poses.end(), std::make_pair(stamp, Pose2()),
                                    [](const auto& a, const auto& b) { return a.first < b.first; });
    if (p != poses.begin()) data->poses[t] = std::prev(p)->second;
  }

  std::cout << "input: bag " << opt.bag << " (" << total << " messages read)\n";
  for (const BagSensor& s : sensors)
    if (s.geometry_errors + s.unknown_frames + s.empty_clouds + s.tf_failures + s.wrong_type > 0)
      std::cout << "sensor " << s.source.name << ": bad scan geometry " << s.geometry_errors << ", unknown frames "
                << s.unknown_frames << ", empty clouds " << s.empty_clouds << ", tf failures " << s.tf_failures
                << ", messages of another type " << s.wrong_type << "\n";
  std::cout << "labels on " << label_topic << ": " << labels.size()
            << (label_type_errors ? " (" + std::to_string(label_type_errors) + " not topo_em/PlaceLabel)" : "") << "\n";
  if (!pose_topic.empty())
    std::cout << "poses on " << pose_topic << ": " << poses.size()
              << (pose_type_errors ? " (" + std::to_string(pose_type_errors) + " of an unsupported type)" : "") << "\n";
  return true;
}

// ---------------------------------------------------------------------------------------------
// CARMEN logs

bool runCarmen(const Options& opt, OfflinePipeline* pipeline, RunData* data, ProgressBar* bar, std::string* error) {
  io::CarmenLog log;
  if (!io::readCarmenLog(opt.carmen, &log, error)) return false;
  CarmenFeedReport report;
  if (!feedCarmenLog(log, pipeline, &report, error,
                     [bar](std::size_t done, std::size_t total) { bar->update("reading", done, total); }))
    return false;
  bar->done();
  data->stamps.clear();
  data->poses.clear();
  std::size_t usable = 0;
  for (const CarmenScanInfo& s : report.scans) {
    data->stamps.push_back(s.timestamp);
    data->poses.push_back({s.pose.x, s.pose.y, true});
    usable += s.usable ? 1 : 0;
  }
  data->labels.assign(report.scans.size(), "");
  if (!report.scans.empty()) {
    data->map_stamp = report.scans.back().timestamp;
    data->map_stamp_set = true;
  }
  std::cout << "input: carmen " << opt.carmen << " (" << report.scans.size() << " " << report.laser_tag
            << " scans, " << usable << " usable; " << log.errors.size() << " malformed lines skipped; "
            << report.other_lasers_ignored << " other laser scans ignored; " << report.sonar_readings
            << " sonar readings";
  if (report.sonar_ignored) std::cout << ", " << report.sonar_ignored << " without a sonar sensor";
  if (report.sonar_unused) std::cout << ", " << report.sonar_unused << " not read: no selected feature uses the sonar";
  std::cout << ")\n";
  std::cout << "carmen " << report.stamps.summary() << "\n";
  std::cout << "carmen clock: scan index; window " << pipeline->config().features.extractor.window << " scans, min_count "
            << pipeline->config().features.extractor.min_count << "; no-return beams at " << report.range_max << " m\n";
  return true;
}

// ---------------------------------------------------------------------------------------------
// Outputs

bool writeTrajectory(const std::string& path, const RunData& data, const std::vector<StateEstimate>& states,
                     std::string* error) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) {
    *error = "cannot write " + path;
    return false;
  }
  out << "index,stamp,x,y,state_id,label\n";
  char buf[128];
  for (std::size_t t = 0; t < data.stamps.size(); ++t) {
    std::snprintf(buf, sizeof buf, "%zu,%.6f,", t, data.stamps[t]);
    out << buf;
    if (t < data.poses.size() && data.poses[t].valid) {
      std::snprintf(buf, sizeof buf, "%.4f,%.4f", data.poses[t].x, data.poses[t].y);
      out << buf;
    } else {
      out << ',';
    }
    out << ',' << (t < states.size() ? std::to_string(states[t].state_id) : "") << ','
        << (t < data.labels.size() ? data.labels[t] : "") << '\n';
  }
  out.close();
  if (!out) {
    *error = "error writing " + path;
    return false;
  }
  return true;
}

std::string plotScript() {
  if (const char* env = std::getenv("TOPO_EM_PLOT_SCRIPT")) return env;
  // Next to the executable: catkin_install_python puts plot_states.py (in devel space, a relay to
  // the source) in the same lib/topo_em directory as this tool.
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n > 0) {
    exe[n] = '\0';
    std::string dir(exe);
    dir = dir.substr(0, dir.rfind('/'));
    const std::string candidate = dir + "/plot_states.py";
    if (access(candidate.c_str(), R_OK) == 0) return candidate;
  }
  // The source tree this binary was compiled from.
  std::string here = __FILE__;
  here = here.substr(0, here.rfind('/'));
  return here + "/plot_states.py";
}

int runProcess(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::cout.flush();
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    execv(argv[0], argv.data());
    std::perror(argv[0]);
    _exit(127);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string tempPath(const std::string& suffix) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir ? dir : "/tmp") + "/topo_em_offline_" + std::to_string(getpid()) + suffix;
}

void printScores(const char* title, const std::vector<int>& clusters, const std::vector<std::string>& labels) {
  const EncodedLabels classes = encodeLabels(labels);
  const ContingencyTable table = contingencyTable(clusters, classes.codes);
  const ClusteringScores s = scoreClustering(table);
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s: observations %zu, states %zu, labels %zu, ari %.4f, nmi %.4f, purity %.4f\n", title,
                s.samples, s.clusters, s.classes, s.adjusted_rand_index, s.normalized_mutual_information, s.purity);
  std::cout << buf;
}

}  // namespace

int run(int argc, char** argv) {
  Options opt;
  std::string error;
  if (!parseCommandLine(argc, argv, &opt, &error)) {
    std::cerr << "offline: " << error << "\n";
    return 2;
  }

  // Parameters: the combined file, then single-nodelet files replacing their section.
  PipelineConfig config;
  std::vector<std::string> warnings;
  std::string text;
  if (!opt.params.empty() &&
      !(readTextFile(opt.params, &text, &error) && parsePipelineConfig(text, &config, &error, &warnings))) {
    std::cerr << "offline: " << opt.params << ": " << error << "\n";
    return 2;
  }
  const std::pair<ConfigSection, const std::string*> sections[] = {{ConfigSection::kFeatures, &opt.features_params},
                                                                   {ConfigSection::kMapper, &opt.mapper_params},
                                                                   {ConfigSection::kLocalizer, &opt.localizer_params}};
  for (const auto& [section, path] : sections) {
    if (path->empty()) continue;
    if (!(readTextFile(*path, &text, &error) && parseConfigSection(section, text, &config, &error, &warnings))) {
      std::cerr << "offline: " << *path << ": " << error << "\n";
      return 2;
    }
  }
  for (const std::string& w : warnings) std::cerr << "offline: warning: " << w << "\n";
  if (!opt.carmen.empty()) {
    opt.carmen_options.features = opt.features;
    const std::string problem = configureForCarmen(opt.carmen_options, &config);
    if (!problem.empty()) {
      std::cerr << "offline: " << problem << "\n";
      return 2;
    }
  } else if (!opt.features.empty()) {
    config.features.extractor.features = opt.features;
  }

  if (opt.refit_growth) config.mapper.refit_growth = *opt.refit_growth;
  config.final_refit = opt.final_refit;
  OfflinePipeline pipeline(config);
  if (!pipeline.ok()) {
    std::cerr << "offline: " << pipeline.error() << "\n";
    return 2;
  }
  core::TopoMap map_in;
  if (!opt.map_in.empty()) {
    if (!io::loadMap(opt.map_in, &map_in, &error) || !io::checkCompatible(map_in, pipeline.featureNames(), &error)) {
      std::cerr << "offline: --map-in " << opt.map_in << ": " << error << "\n";
      return 2;
    }
    pipeline.disableMapping();
  }
  const auto start = std::chrono::steady_clock::now();
  ProgressBar bar(opt.progress);
  RunData data;
  const bool read = opt.carmen.empty() ? runBag(opt, &pipeline, &data, &bar, &error)
                                       : runCarmen(opt, &pipeline, &data, &bar, &error);
  if (!read) {
    std::cerr << "offline: " << error << "\n";
    return data.bag_needs_reindex ? 3 : 1;
  }
  const auto read_done = std::chrono::steady_clock::now();
  const PipelineResult result = opt.map_in.empty() ? pipeline.finish(opt.viterbi) : pipeline.localize(map_in, opt.viterbi);
  const auto end = std::chrono::steady_clock::now();
  const PipelineCounters& c = pipeline.counters();
  const auto& names = pipeline.featureNames();

  std::cout << "features:";
  for (const std::string& n : names) std::cout << ' ' << n;
  std::cout << "\n";
  char buf[512];
  const double pct = c.observations ? 100.0 * static_cast<double>(c.complete_observations) / static_cast<double>(c.observations) : 0.0;
  std::snprintf(buf, sizeof buf, "observations: %zu (complete features: %zu = %.1f%%, none: %zu)\n", c.observations,
                c.complete_observations, pct, c.empty_observations);
  std::cout << buf;
  std::cout << "readings: " << c.readings << " (ignored: " << c.readings_ignored << ", time resets: " << c.time_resets;
  if (c.readings_unused) std::cout << ", of sensors no selected feature uses: " << c.readings_unused;
  std::cout << ")\n";
  std::snprintf(buf, sizeof buf, "refits: %zu (not fitted: %zu, unconverged: %zu, scheduled but left out by --refit-growth: %zu), %.1f ms\n",
                c.refits, c.refits_not_fitted, c.refits_unconverged, c.refits_skipped, c.refit_wall_ms);
  std::cout << buf;

  if (!opt.features_out.empty() && !writeFeaturesCsv(opt.features_out, names, data.stamps, pipeline.observations(), &error)) {
    std::cerr << "offline: " << error << "\n";
    return 1;
  }
  if (!result.ok) {
    std::cerr << "offline: " << result.error << "\n";
    return 1;
  }
  std::cout << "states: " << result.map.numStates() << (opt.map_in.empty() ? "" : " (from --map-in, localisation only)") << "\n";
  std::snprintf(buf, sizeof buf, "sample size: autocorrelation time %.2f observations, effective observations %.1f of %zu\n",
                result.map.report.autocorrelation_time, result.map.report.effective_observations,
                result.map.report.observations_used);
  std::cout << buf;
  std::cout << "localizer: " << (opt.viterbi ? "viterbi" : "filter") << ", resets " << c.localizer_resets
            << ", unlikely observations " << c.unlikely_steps << "\n";
  std::cout << "EM kernels: " << core::em_kernels::kernelName() << " (TOPO_EM_EM_KERNEL forces one)\n";
  // CPU time too: on a shared machine the wall time measures the other jobs as well.
  std::snprintf(buf, sizeof buf,
                "time: %.1f ms (reading and mapping %.1f ms, final refit and localisation %.1f ms; process CPU %.1f ms)\n",
                std::chrono::duration<double, std::milli>(end - start).count(),
                std::chrono::duration<double, std::milli>(read_done - start).count(),
                std::chrono::duration<double, std::milli>(end - read_done).count(),
                1e3 * static_cast<double>(std::clock()) / CLOCKS_PER_SEC);
  std::cout << buf;

  core::TopoMap map = result.map;
  if (data.map_stamp_set && opt.map_in.empty()) map.stamp = data.map_stamp;
  const std::string map_path = !opt.map_out.empty() ? opt.map_out : !opt.plot.empty() ? tempPath(".map.yaml") : "";
  if (!map_path.empty() && !io::saveMap(map, map_path, &error)) {
    std::cerr << "offline: " << error << "\n";
    return 1;
  }
  if (!opt.states_out.empty() && !writeStatesCsv(opt.states_out, data.stamps, result.states, &error)) {
    std::cerr << "offline: " << error << "\n";
    return 1;
  }

  if (!opt.labels.empty()) {
    std::size_t outside = 0;
    if (!readLabelsCsv(opt.labels, data.stamps.size(), &data.labels, &outside, &error)) {
      std::cerr << "offline: " << error << "\n";
      return 1;
    }
    if (outside) std::cout << "labels: " << outside << " rows beyond the " << data.stamps.size() << " observations ignored\n";
  }
  std::vector<int> clusters, clusters_complete;
  std::vector<std::string> labels, labels_complete;
  for (std::size_t t = 0; t < data.labels.size() && t < result.states.size(); ++t) {
    if (data.labels[t].empty()) continue;
    clusters.push_back(static_cast<int>(result.states[t].state_id));
    labels.push_back(data.labels[t]);
    const Eigen::VectorXd& v = pipeline.observations()[t].values;
    if (v.allFinite()) {
      clusters_complete.push_back(clusters.back());
      labels_complete.push_back(labels.back());
    }
  }
  if (!labels.empty()) {
    printScores("scores", clusters, labels);
    printScores("scores (complete features)", clusters_complete, labels_complete);
    const EncodedLabels classes = encodeLabels(labels);
    const ContingencyTable table = contingencyTable(clusters, classes.codes);
    std::cout << "confusion:\n" << formatContingencyTable(table, {}, classes.names);
    std::cout << "majority mapping:";
    for (const auto& [state, label] : majorityMapping(table))
      std::cout << " " << state << "->" << classes.names[static_cast<std::size_t>(label)];
    std::cout << "\n";
  } else if (!opt.labels.empty() || !opt.carmen.empty()) {
    std::cout << "labels: none\n";
  }

  const std::string trajectory = !opt.trajectory_out.empty() ? opt.trajectory_out : !opt.plot.empty() ? tempPath(".csv") : "";
  if (!trajectory.empty() && !writeTrajectory(trajectory, data, result.states, &error)) {
    std::cerr << "offline: " << error << "\n";
    return 1;
  }
  if (!opt.plot.empty()) {
    const char* python = std::getenv("TOPO_EM_PYTHON");
    const int rc = runProcess({python ? python : "/usr/bin/python3", plotScript(), "--trajectory", trajectory, "--map",
                               map_path, "--out", opt.plot});
    if (opt.trajectory_out.empty()) std::remove(trajectory.c_str());
    if (opt.map_out.empty()) std::remove(map_path.c_str());
    if (rc != 0) {
      std::cerr << "offline: " << plotScript() << " failed (exit " << rc
                << "); write --map-out and --trajectory-out and run it by hand (its --help shows how)\n";
      return 1;
    }
    std::cout << "plot: " << opt.plot << "\n";
  }
  return 0;
}

}  // namespace tools
}  // namespace topo_em

int main(int argc, char** argv) {
  try {
    return topo_em::tools::run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "offline: " << e.what() << "\n";
    return 1;
  }
}

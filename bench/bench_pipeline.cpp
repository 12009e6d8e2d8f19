// Pipeline benchmark (issue 7b): the three real nodelets (topo_em/features, topo_em/mapper,
// topo_em/localizer) loaded into this process by nodelet::Loader, as a nodelet manager loads
// them (same worker pool, intra-process zero-copy transport for shared_ptr publications), fed
// the /scan and /sonar messages of a bag in stamp order, with /clock published from the bag
// stamps (the nodelets run on sim time). Not a test: it prints what it measured.
//
//   offline: as fast as the pipeline takes them: at most --window scans in flight, a scan
//            leaving flight when its State arrives (or, before the localizer has a map, its
//            Observation), so no subscriber queue ever overflows. Real-time factor = bag
//            duration / wall time until both the last State and the TopoMap of the mapper's
//            last re-fit (core::RefitSchedule over the Observations received, with the
//            /topo_mapper refit_* parameters: the one the nodelet ran last) have arrived.
//   live:    messages published at the bag's own pace (wall clock), no flow control.
// Both: CPU time of the process per observation (getrusage: all threads, this publisher
// included) and latency = scan publication -> receipt of the State with that scan's stamp
// (p50/p90/p99/max), and per-thread CPU so the mapper's re-fit thread can be told apart.
// The features nodelet holds a scan until the other sensors' readings of its stamp can no longer
// come (core/stamp_sync.h: a sonar reading stamped at or after it, or any message ~sync_slop
// newer): the part of the latency after the publication of the message that completed the
// scan's stamp is reported as the processing latency, the part before as the sync wait.
//
// The nodelets' parameters must already be on the parameter server under /topo_features,
// /topo_mapper and /topo_localizer (bench/run_pipeline_bench.sh loads launch/config/*.yaml there
// with rosparam, as launch/pipeline.launch does); the program refuses to run without them.
//
// Usage: bench_pipeline --bag FILE --mode offline|live [--window N (32), <= 40] [--threads N (4)]
//                       [--latency-csv FILE] [--timeout S (300)]
#include <sys/resource.h>
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nodelet/loader.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/LaserScan.h>
#include <sensor_msgs/PointCloud.h>

#include <topo_em/Observation.h>
#include <topo_em/core/features.h>
#include <topo_em/core/online_mapper.h>
#include <topo_em/State.h>
#include <topo_em/TopoMap.h>

namespace {

using Clock = std::chrono::steady_clock;

struct Options {
  std::string bag;
  std::string mode;
  int window = 32;  // < the features nodelet's scan queue (50): more in flight would drop scans
  int threads = 4;  // pipeline.launch: num_worker_threads
  std::string latency_csv;
  double timeout = 300.0;  // [s] wall, for the whole run
};

bool parseArgs(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return false;
    const std::string v = argv[++i];
    if (a == "--bag") o->bag = v;
    else if (a == "--mode") o->mode = v;
    else if (a == "--window") o->window = std::atoi(v.c_str());
    else if (a == "--threads") o->threads = std::atoi(v.c_str());
    else if (a == "--latency-csv") o->latency_csv = v;
    else if (a == "--timeout") o->timeout = std::atof(v.c_str());
    else return false;
  }
  return !o->bag.empty() && (o->mode == "offline" || o->mode == "live") && o->window >= 1 && o->window <= 40 &&
         o->threads >= 1 && o->timeout > 0.0;
}

Clock::duration toDuration(double seconds) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

double cpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// utime + stime of every thread of this process [s], by thread id.
std::map<long, double> threadCpu() {
  std::map<long, double> out;
  const long tick = sysconf(_SC_CLK_TCK);
  DIR* dir = opendir("/proc/self/task");
  if (!dir) return out;
  while (dirent* e = readdir(dir)) {
    const long tid = std::atol(e->d_name);
    if (tid <= 0) continue;
    std::ifstream in(std::string("/proc/self/task/") + e->d_name + "/stat");
    std::string stat;
    std::getline(in, stat);
    const std::size_t close = stat.rfind(')');  // comm may contain spaces
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    std::string field;
    double utime = 0, stime = 0;
    for (int k = 3; k <= 15 && rest >> field; ++k) {
      if (k == 14) utime = std::atof(field.c_str());
      if (k == 15) stime = std::atof(field.c_str());
    }
    out[tid] = (utime + stime) / static_cast<double>(tick);
  }
  closedir(dir);
  return out;
}

// The machine's CPU time so far, from /proc/stat's "cpu" line [clock ticks, all CPUs]: the total
// and its steal part (time the hypervisor ran something else while this VM wanted the CPU; 0 on
// bare metal). On a shared VM the live latency tail follows it (README, Benchmarks).
struct MachineCpu {
  double total = 0.0, steal = 0.0;
  bool known = false;
};
MachineCpu machineCpu() {
  MachineCpu m;
  std::ifstream in("/proc/stat");
  std::string cpu;
  if (!(in >> cpu) || cpu != "cpu") return m;
  double v = 0.0;
  for (int k = 1; k <= 8 && in >> v; ++k) {  // user nice system idle iowait irq softirq steal
    m.total += v;
    if (k == 8) {
      m.steal = v;
      m.known = true;
    }
  }
  return m;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// One message of the bag, instantiated before the clock starts (bag reading is not timed).
struct Item {
  ros::Time time;
  sensor_msgs::LaserScan::ConstPtr scan;
  sensor_msgs::PointCloud::ConstPtr sonar;
  bool observed = false;  ///< a scan the features nodelet publishes an Observation on
};

// What the pipeline sent back, shared between the receiving thread and the publisher.
class Tracker {
 public:
  explicit Tracker(std::size_t scans) { observations_.reserve(scans); }

  /// observed: a scan that gets an Observation; the others leave flight with the next one that does.
  void published(const ros::Time& stamp, Clock::time_point at, bool observed) {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_[stamp] = {at, observed};
    observed_pending_ += observed ? 1 : 0;
  }

  void onObservation(const topo_em::Observation::ConstPtr& msg) {
    const Clock::time_point now = Clock::now();
    std::lock_guard<std::mutex> lock(mutex_);
    observed_at_[msg->header.stamp] = now;
    bool any = false;
    for (const auto& f : msg->features) any = any || !f.missing;
    observations_.emplace_back(msg->header.stamp, any);
    // Before the localizer has a map it publishes no State: the Observation ends the flight.
    if (!have_map_) retire(msg->header.stamp, nullptr);
  }

  void onState(const topo_em::State::ConstPtr& msg) {
    const Clock::time_point now = Clock::now();
    std::lock_guard<std::mutex> lock(mutex_);
    ++states_;
    have_map_ = true;  // also in localisation-only mode (~map_file), where no TopoMap comes
    last_state_ = now;
    retire(msg->header.stamp, &now);
  }

  void onMap(const topo_em::TopoMap::ConstPtr& msg) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++maps_;
    have_map_ = true;
    newest_map_stamp_ = std::max(newest_map_stamp_, msg->header.stamp);
    last_map_ = Clock::now();
    changed_.notify_all();
  }

  /// Blocks until fewer than `window` scans are in flight; a scan stuck longer than `stuck`
  /// (the race at the first map: the localizer had none when its Observation came, this
  /// process already had one) is retired without a latency and counted.
  void waitBelow(std::size_t window, std::chrono::milliseconds stuck) {
    std::unique_lock<std::mutex> lock(mutex_);
    while (pending_.size() >= window) {
      if (changed_.wait_for(lock, stuck) == std::cv_status::timeout && pending_.size() >= window) {
        eraseFirst();
        ++stuck_;
      }
    }
  }

  /// Waits until nothing is in flight and a TopoMap with stamp >= map_target arrived, or the deadline.
  bool waitDone(const ros::Time& map_target, Clock::time_point deadline, std::chrono::milliseconds stuck) {
    std::unique_lock<std::mutex> lock(mutex_);
    Clock::time_point last_change = Clock::now();
    // Scans after the last observed one never leave flight: they need no answer.
    while (!(observed_pending_ == 0 && newest_map_stamp_ >= map_target)) {
      if (Clock::now() > deadline) return false;
      if (changed_.wait_for(lock, std::chrono::milliseconds(10)) == std::cv_status::no_timeout)
        last_change = Clock::now();
      if (observed_pending_ > 0 && Clock::now() - last_change > stuck) {
        while (!pending_.begin()->second.second) pending_.erase(pending_.begin());
        eraseFirst();
        ++stuck_;
        last_change = Clock::now();
      }
    }
    return true;
  }

  // Read after the run (the lock makes the reads safe while callbacks still trickle in).
  std::mutex& mutex() { return mutex_; }
  std::vector<double> latenciesMs() const { return latencies_ms_; }
  /// A timed State: its stamp, scan publication -> State receipt, and -> receipt of the
  /// Observation of that stamp here (-1: none received), both in ms.
  struct LatencyRow {
    ros::Time stamp;
    double ms;
    double to_observation_ms;
  };
  std::vector<LatencyRow> latencyRows() const { return latency_rows_; }
  std::size_t observations() const { return observations_.size(); }
  std::size_t states() const { return states_; }
  std::size_t maps() const { return maps_; }
  std::size_t stuck() const { return stuck_; }
  std::size_t unmatchedStates() const { return unmatched_; }
  Clock::time_point lastState() const { return last_state_; }
  Clock::time_point lastMap() const { return last_map_; }
  ros::Time newestMapStamp() const { return newest_map_stamp_; }
  /// The number of Observations after which the mapper's last re-fit ran: its schedule
  /// (core::RefitSchedule) over the Observations received, the store counting those with a
  /// feature present (the mapper stores no all-missing one), up to store_capacity; 0 = none.
  std::size_t lastRefitAfter(const topo_em::core::RefitScheduleParams& params, std::size_t store_capacity) const {
    topo_em::core::RefitSchedule schedule;
    std::size_t stored = 0, last = 0;
    for (std::size_t k = 0; k < observations_.size(); ++k) {
      stored = std::min(store_capacity, stored + (observations_[k].second ? 1 : 0));
      if (schedule.observe(observations_[k].first.toSec(), stored, params) ==
          topo_em::core::RefitSchedule::Decision::kRefit)
        last = k + 1;
    }
    return last;
  }

  /// Newest stamp among the first n Observations that had a feature present (what the mapper
  /// has stored after its n-th Observation), or zero time.
  ros::Time storedStamp(std::size_t n) const {
    ros::Time newest;
    for (std::size_t k = 0; k < n && k < observations_.size(); ++k)
      if (observations_[k].second) newest = std::max(newest, observations_[k].first);
    return newest;
  }

 private:
  // Caller holds mutex_.
  // An answer for `stamp` also retires the unobserved scans before it (the features nodelet
  // takes scans in order).
  void retire(const ros::Time& stamp, const Clock::time_point* received) {
    const auto it = pending_.find(stamp);
    if (it == pending_.end()) {
      if (received) ++unmatched_;  // its scan was already retired (stuck) or is unknown
      return;
    }
    if (received) {
      const double ms = std::chrono::duration<double, std::milli>(*received - it->second.first).count();
      const auto o = observed_at_.find(stamp);
      const double to_observation =
          o == observed_at_.end() ? -1.0 : std::chrono::duration<double, std::milli>(o->second - it->second.first).count();
      latencies_ms_.push_back(ms);
      latency_rows_.push_back({stamp, ms, to_observation});
    }
    observed_at_.erase(observed_at_.begin(), observed_at_.upper_bound(stamp));
    while (pending_.begin() != it) eraseFirst();
    eraseFirst();
    changed_.notify_all();
  }
  void eraseFirst() {
    observed_pending_ -= pending_.begin()->second.second ? 1 : 0;
    pending_.erase(pending_.begin());
  }

  std::mutex mutex_;
  std::condition_variable changed_;
  std::map<ros::Time, std::pair<Clock::time_point, bool>> pending_;  // scans in flight, by stamp: published, observed
  std::size_t observed_pending_ = 0;
  std::vector<double> latencies_ms_;
  std::vector<LatencyRow> latency_rows_;
  std::map<ros::Time, Clock::time_point> observed_at_;  // Observation receipt, by stamp, until its State
  std::vector<std::pair<ros::Time, bool>> observations_;  // stamp, a feature present; receipt order
  std::size_t states_ = 0, maps_ = 0, stuck_ = 0, unmatched_ = 0;
  bool have_map_ = false;
  ros::Time newest_map_stamp_;
  Clock::time_point last_state_, last_map_;
};

template <typename Pub>
bool waitForSubscribers(const Pub& pub, const char* what, double seconds) {
  const Clock::time_point until = Clock::now() + toDuration(seconds);
  while (pub.getNumSubscribers() == 0) {
    if (Clock::now() > until) {
      std::fprintf(stderr, "bench_pipeline: nothing subscribed to %s\n", what);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "topo_em_bench", ros::init_options::NoSigintHandler);
  Options opt;
  if (!parseArgs(argc, argv, &opt)) {
    std::fprintf(stderr,
                 "usage: %s --bag FILE --mode offline|live [--window N (32), <= 40] [--threads N (4)] "
                 "[--latency-csv FILE] [--timeout S (300)]\n",
                 argv[0]);
    return 2;
  }
  if (!ros::master::check()) {
    std::fprintf(stderr, "bench_pipeline: no ROS master at %s\n", ros::master::getURI().c_str());
    return 2;
  }
  // The nodelets' windows, timeouts and diagnostics then run on the bag's time (/clock below).
  ros::param::set("/use_sim_time", true);
  for (const char* key :
       {"/topo_features/features", "/topo_mapper/store_capacity", "/topo_localizer/transition_floor"}) {
    if (!ros::param::has(key)) {
      std::fprintf(stderr, "bench_pipeline: %s is not set: load launch/config/*.yaml first (run_pipeline_bench.sh)\n",
                   key);
      return 2;
    }
  }
  // The mapper's re-fit schedule, its defaults where a key is not set.
  topo_em::core::RefitScheduleParams schedule;
  ros::param::get("/topo_mapper/refit_period_observations", schedule.period_observations);
  ros::param::get("/topo_mapper/refit_period", schedule.period_seconds);
  ros::param::get("/topo_mapper/refit_growth", schedule.growth);
  ros::param::get("/topo_mapper/refit_max_interval", schedule.max_interval);
  int store_capacity = 20000;
  ros::param::get("/topo_mapper/store_capacity", store_capacity);
  // With ~min_publish_interval only some scans get an Observation (and a State): the same
  // decimator says which; only those are in flight and timed.
  double min_publish_interval = 0.0;
  ros::param::get("/topo_features/min_publish_interval", min_publish_interval);
  topo_em::core::StampDecimator decimator(min_publish_interval);

  // The bag, instantiated up front.
  std::vector<Item> items;
  std::size_t scans = 0, all_scans = 0;  // those with an Observation, all
  const Clock::time_point load_start = Clock::now();
  try {
    rosbag::Bag bag(opt.bag, rosbag::bagmode::Read);
    rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{"/scan", "/sonar"}));
    for (const rosbag::MessageInstance& m : view) {
      Item it;
      it.time = m.getTime();
      it.scan = m.instantiate<sensor_msgs::LaserScan>();
      if (!it.scan) it.sonar = m.instantiate<sensor_msgs::PointCloud>();
      if (!it.scan && !it.sonar) continue;
      it.observed = it.scan && decimator.pass(it.scan->header.stamp.toSec());
      scans += it.observed ? 1 : 0;
      all_scans += it.scan ? 1 : 0;
      items.push_back(std::move(it));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_pipeline: %s: %s\n", opt.bag.c_str(), e.what());
    return 2;
  }
  if (scans == 0) {
    std::fprintf(stderr, "bench_pipeline: no /scan in %s\n", opt.bag.c_str());
    return 2;
  }
  const double load_s = std::chrono::duration<double>(Clock::now() - load_start).count();
  const double bag_s = (items.back().time - items.front().time).toSec();

  ros::NodeHandle nh;
  if (!ros::Time::isSimTime()) {
    std::fprintf(stderr, "bench_pipeline: not on sim time\n");
    return 2;
  }
  ros::Publisher clock_pub = nh.advertise<rosgraph_msgs::Clock>("/clock", 10);
  ros::Publisher scan_pub = nh.advertise<sensor_msgs::LaserScan>("scan", 100);
  ros::Publisher sonar_pub = nh.advertise<sensor_msgs::PointCloud>("sonar", 100);
  auto publishClock = [&](const ros::Time& t) {
    rosgraph_msgs::ClockPtr c(new rosgraph_msgs::Clock);
    c->clock = t;
    clock_pub.publish(rosgraph_msgs::ClockConstPtr(c));
  };
  // Time starts just before the first message, so the nodelets' start-up sees a valid clock.
  const ros::Time t0 = items.front().time - ros::Duration(0.001);
  publishClock(t0);

  // This process's own callbacks on their own queue and thread, away from the nodelets' pool.
  Tracker tracker(scans);
  ros::NodeHandle own;
  ros::CallbackQueue queue;
  own.setCallbackQueue(&queue);
  const ros::TransportHints hints = ros::TransportHints().tcpNoDelay();
  ros::Subscriber obs_sub = own.subscribe("observation", 100000, &Tracker::onObservation, &tracker, hints);
  ros::Subscriber state_sub = own.subscribe("state", 100000, &Tracker::onState, &tracker, hints);
  ros::Subscriber map_sub = own.subscribe("topo_map", 1000, &Tracker::onMap, &tracker, hints);
  ros::AsyncSpinner spinner(1, &queue);
  spinner.start();

  // The manager: num_worker_threads as in launch/pipeline.launch, the three nodelets under the
  // names pipeline.launch gives them, so their private parameters are the loaded yaml files.
  ros::param::set("~num_worker_threads", opt.threads);
  nodelet::Loader manager(false);
  const nodelet::M_string remappings;
  const nodelet::V_string args;
  for (const auto& n : {std::make_pair("/topo_features", "topo_em/features"),
                        std::make_pair("/topo_mapper", "topo_em/mapper"),
                        std::make_pair("/topo_localizer", "topo_em/localizer")}) {
    if (!manager.load(n.first, n.second, remappings, args)) {
      std::fprintf(stderr, "bench_pipeline: cannot load %s (%s): is the workspace sourced?\n", n.second, n.first);
      return 2;
    }
  }
  if (!waitForSubscribers(scan_pub, "/scan", 10)) return 2;
  // The features nodelet subscribes to /sonar only when a selected feature uses the sonar (the
  // shipped features.yaml: none); load() ran its onInit, so its subscriptions exist by now.
  const bool sonar_used = sonar_pub.getNumSubscribers() > 0;
  std::printf("/sonar: %s\n", sonar_used ? "subscribed" : "not subscribed (no selected feature uses the sonar)");
  for (int k = 0; k < 1000 && (obs_sub.getNumPublishers() == 0 || state_sub.getNumPublishers() == 0 ||
                                map_sub.getNumPublishers() == 0);
       ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (obs_sub.getNumPublishers() == 0 || state_sub.getNumPublishers() == 0) {
    std::fprintf(stderr, "bench_pipeline: /observation or /state not connected\n");
    return 2;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let start-up traffic settle

  const std::map<long, double> threads_before = threadCpu();
  const MachineCpu machine_before = machineCpu();
  const double cpu0 = cpuSeconds();
  const Clock::time_point start = Clock::now();
  const Clock::time_point deadline = start + std::chrono::seconds(static_cast<long>(opt.timeout));
  const bool live = opt.mode == "live";
  const std::size_t window = live ? items.size() + 1 : static_cast<std::size_t>(opt.window);
  const auto stuck = std::chrono::milliseconds(live ? 2000 : 500);
  ros::Time last_clock = t0;
  bool timed_out = false;
  std::vector<Clock::time_point> published_at(items.size());
  for (std::size_t i = 0; i < items.size(); ++i) {
    const Item& it = items[i];
    if (Clock::now() > deadline) {
      timed_out = true;
      break;
    }
    if (live) {
      const Clock::time_point due = start + toDuration((it.time - items.front().time).toSec());
      std::this_thread::sleep_until(due);
    } else if (it.observed) {
      tracker.waitBelow(window, stuck);
    }
    if (it.time > last_clock) {
      publishClock(it.time);
      last_clock = it.time;
    }
    published_at[i] = Clock::now();
    if (it.scan) {
      tracker.published(it.scan->header.stamp, published_at[i], it.observed);
      scan_pub.publish(it.scan);
    } else {
      sonar_pub.publish(it.sonar);
    }
  }
  const Clock::time_point published_all = Clock::now();

  // Done when every scan has its State and the map of the mapper's last re-fit arrived. The
  // mapper's schedule counts every Observation it receives (empty ones too: the nodelet counts
  // messages), and that map's stamp is the newest observation it stored.
  std::size_t total_observations = 0;
  {
    const Clock::time_point until = std::min(deadline, Clock::now() + std::chrono::seconds(10));
    while (Clock::now() < until) {
      {
        std::lock_guard<std::mutex> lock(tracker.mutex());
        total_observations = tracker.observations();
      }
      if (total_observations >= scans) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  ros::Time map_target;
  {
    std::lock_guard<std::mutex> lock(tracker.mutex());
    map_target = tracker.storedStamp(
        tracker.lastRefitAfter(schedule, static_cast<std::size_t>(std::max(1, store_capacity))));
  }
  const bool complete = tracker.waitDone(map_target, deadline, stuck) && !timed_out;
  const Clock::time_point end = Clock::now();
  const double cpu = cpuSeconds() - cpu0;
  const std::map<long, double> threads_after = threadCpu();
  const MachineCpu machine_after = machineCpu();

  std::lock_guard<std::mutex> lock(tracker.mutex());
  // 0 when none arrived (then the real-time factors below are 0 too: nothing was localised).
  const double to_states =
      tracker.states() ? std::chrono::duration<double>(tracker.lastState() - start).count() : 0.0;
  const double to_map = tracker.maps() ? std::chrono::duration<double>(tracker.lastMap() - start).count() : 0.0;
  const double slowest = std::max(to_states, to_map);
  const double to_end = std::chrono::duration<double>(end - start).count();
  const double publish_s = std::chrono::duration<double>(published_all - start).count();
  const std::vector<double> lat = tracker.latenciesMs();
  const std::size_t obs = tracker.observations();

  std::printf("mode %s%s: bag %s, %.2f s, %zu messages (%zu /scan, %zu /sonar), loaded in %.2f s (not timed)\n",
              opt.mode.c_str(), live ? "" : (" (window " + std::to_string(opt.window) + ")").c_str(), opt.bag.c_str(),
              bag_s, items.size(), all_scans, items.size() - all_scans, load_s);
  std::printf("received: %zu Observations, %zu States, %zu TopoMaps (last map stamp %.3f, wanted >= %.3f)%s\n", obs,
              tracker.states(), tracker.maps(), tracker.newestMapStamp().toSec(), map_target.toSec(),
              complete ? "" : "  -- INCOMPLETE (timeout)");
  std::printf("flow: scans retired without a State after waiting (start-up race) %zu, States for retired scans %zu\n",
              tracker.stuck(), tracker.unmatchedStates());
  std::printf("wall: all published %.3f s, last State %.3f s, last TopoMap %.3f s, done %.3f s\n", publish_s, to_states,
              to_map, to_end);
  std::printf("real-time factor: %.1fx (to the last State and the final TopoMap); %.1fx to the last State only\n",
              slowest > 0.0 ? bag_s / slowest : 0.0, to_states > 0.0 ? bag_s / to_states : 0.0);
  std::printf("CPU: %.3f s process total = %.1f us per observation (%zu observations), %.1f us per scan\n", cpu,
              1e6 * cpu / static_cast<double>(std::max<std::size_t>(1, obs)), obs,
              1e6 * cpu / static_cast<double>(std::max<std::size_t>(1, all_scans)));
  const auto over_2ms = std::count_if(lat.begin(), lat.end(), [](double ms) { return ms > 2.0; });
  std::printf("latency scan -> State [ms] over %zu States: p50 %.3f, p90 %.3f, p99 %.3f, max %.3f; %td over 2 ms\n",
              lat.size(), percentile(lat, 0.5), percentile(lat, 0.9), percentile(lat, 0.99),
              lat.empty() ? 0.0 : *std::max_element(lat.begin(), lat.end()), over_2ms);
  // The sync wait of each timed scan: from its publication to the first moment the features
  // nodelet may release it (StampSync::due): the publication of a sonar message stamped at or
  // after the scan, or of a message sync_slop newer once the scan is sync_slop old in wall time.
  double slop = 0.05;
  ros::param::get("/topo_features/sync_slop", slop);
  std::map<ros::Time, double> wait_ms;
  {
    ros::Time newest_sonar, newest;
    std::vector<std::size_t> waiting;  // observed scans not yet due, by item index
    for (std::size_t i = 0; i < items.size() && published_at[i] != Clock::time_point(); ++i) {
      const ros::Time stamp = items[i].scan ? items[i].scan->header.stamp : items[i].sonar->header.stamp;
      newest = std::max(newest, stamp);
      if (items[i].sonar) newest_sonar = std::max(newest_sonar, stamp);
      if (items[i].observed) waiting.push_back(i);
      std::vector<std::size_t> still;
      for (std::size_t s : waiting) {
        const ros::Time t = items[s].scan->header.stamp;
        if (!sonar_used || newest_sonar >= t)  // without the sonar a scan waits for nothing
          wait_ms[t] = std::chrono::duration<double, std::milli>(published_at[i] - published_at[s]).count();
        else if ((newest - t).toSec() >= slop)
          wait_ms[t] = std::max(1e3 * slop,
                                std::chrono::duration<double, std::milli>(published_at[i] - published_at[s]).count());
        else
          still.push_back(s);
      }
      waiting.swap(still);
    }
  }
  std::vector<double> processing, waits, to_observation, observation_to_state;
  for (const auto& r : tracker.latencyRows()) {
    if (r.to_observation_ms >= 0.0) {
      to_observation.push_back(r.to_observation_ms);
      observation_to_state.push_back(r.ms - r.to_observation_ms);
    }
    const auto w = wait_ms.find(r.stamp);
    if (w == wait_ms.end()) continue;  // released by the wall timeout (the end): not timed here
    waits.push_back(w->second);
    processing.push_back(r.ms - w->second);
  }
  const auto proc_over_2ms = std::count_if(processing.begin(), processing.end(), [](double ms) { return ms > 2.0; });
  std::printf("sync wait (scan published -> the message completing its stamp published) [ms], sync_slop %.3f s: "
              "p50 %.3f, p99 %.3f, max %.3f\n", slop, percentile(waits, 0.5), percentile(waits, 0.99),
              waits.empty() ? 0.0 : *std::max_element(waits.begin(), waits.end()));
  std::printf("processing latency (that message -> State) [ms] over %zu States: p50 %.3f, p90 %.3f, p99 %.3f, "
              "max %.3f; %td over 2 ms\n", processing.size(), percentile(processing, 0.5), percentile(processing, 0.9),
              percentile(processing, 0.99),
              processing.empty() ? 0.0 : *std::max_element(processing.begin(), processing.end()), proc_over_2ms);
  // Where the latency goes: scan publication -> the Observation's receipt here (the features
  // nodelet and one intra-process hop) and from there to the State's receipt (the localizer,
  // which takes the same Observation, and one more hop). Each State's two parts add to its
  // latency; the percentiles of the parts need not.
  std::printf("split [ms] over %zu States: scan -> Observation p50 %.3f, p99 %.3f, max %.3f; "
              "Observation -> State p50 %.3f, p99 %.3f, max %.3f\n", to_observation.size(),
              percentile(to_observation, 0.5), percentile(to_observation, 0.99),
              to_observation.empty() ? 0.0 : *std::max_element(to_observation.begin(), to_observation.end()),
              percentile(observation_to_state, 0.5), percentile(observation_to_state, 0.99),
              observation_to_state.empty() ? 0.0
                                           : *std::max_element(observation_to_state.begin(), observation_to_state.end()));
  // Per-thread CPU during the run, largest first (the mapper's re-fit worker is its own thread).
  std::vector<std::pair<double, long>> per_thread;
  for (const auto& t : threads_after) {
    const auto b = threads_before.find(t.first);
    per_thread.emplace_back(t.second - (b == threads_before.end() ? 0.0 : b->second), t.first);
  }
  std::sort(per_thread.rbegin(), per_thread.rend());
  std::printf("threads by CPU during the run [s]:");
  for (std::size_t k = 0; k < per_thread.size() && k < 6; ++k)
    std::printf(" %s%.3f", per_thread[k].second == static_cast<long>(getpid()) ? "main(publisher)=" : "",
                per_thread[k].first);
  std::printf("\n");
  const double machine_ticks = machine_after.total - machine_before.total;
  if (!machine_before.known || !machine_after.known)
    std::printf("host steal during the run: unknown (/proc/stat has no steal field)\n");
  else if (machine_ticks <= 0.0)
    std::printf("host steal during the run: unknown (no clock tick elapsed)\n");
  else
    std::printf("host steal during the run: %.2f %% of this machine's CPU time (/proc/stat, %.0f ticks of "
                "1/%ld s over all CPUs; the hypervisor serving other guests)\n",
                100.0 * (machine_after.steal - machine_before.steal) / machine_ticks, machine_ticks,
                sysconf(_SC_CLK_TCK));
  if (!opt.latency_csv.empty()) {
    std::FILE* f = std::fopen(opt.latency_csv.c_str(), "w");
    if (f) {
      std::fprintf(f, "stamp,latency_ms,to_observation_ms\n");
      for (const auto& r : tracker.latencyRows())
        std::fprintf(f, "%.6f,%.6f,%.6f\n", r.stamp.toSec(), r.ms, r.to_observation_ms);
      std::fclose(f);
    }
  }
  std::fflush(stdout);
  spinner.stop();
  // Exit without unloading: the mapper's destructor would wait for a re-fit in progress, and
  // nothing here needs a clean unload.
  std::_Exit(complete ? 0 : 1);
}

// The three nodelets in one manager (nodelet::Loader, in this process, as launch/pipeline.launch
// runs them) hand their messages to the other nodelets of the manager without serialising them:
// the Observation, the State and the TopoMap are published as shared pointers.
//
// How a subscriber in the same process can tell: roscpp hands a message published as a pointer
// on as that very object, untouched, whereas a message published by value is serialised, and
// its PollManager thread writes the publication's sequence number into the serialised header
// (header.seq 0, 1, 2, ...) before each subscription deserialises its copy. The nodelets leave
// header.seq at 0, so a message that arrives with seq > 0 went through serialisation. A by-value
// publish cost the pipeline benchmark 40 % of its CPU offline (serialisation, deserialisation
// per subscription, and a pipe write that wakes the PollManager thread per message). The control
// topics below check that this roscpp still tells the two apart.
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <boost/make_shared.hpp>
#include <gtest/gtest.h>
#include <nodelet/loader.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/LaserScan.h>
#include <unistd.h>

#include <topo_em/LoadMap.h>
#include <topo_em/Observation.h>
#include <topo_em/State.h>
#include <topo_em/TopoMap.h>

#include "../repo_files.h"
#include "rosparam_load.h"

namespace {

using Clock = std::chrono::steady_clock;
using topo_em::test::repoDir;
using topo_em::test::rosparamLoadFile;

// What an in-process subscriber saw of one topic: messages, and how many came renumbered.
struct Seen {
  std::size_t messages = 0;
  std::size_t renumbered = 0;  // header.seq > 0: a copy deserialised from roscpp's serialised bytes
};

class Receiver {
 public:
  template <typename M>
  void on(const boost::shared_ptr<const M>& msg, Seen* seen) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++seen->messages;
    if (msg->header.seq > 0) ++seen->renumbered;
    changed_.notify_all();
  }
  // Waits until done() holds (under the lock) or `seconds` pass.
  template <typename Pred>
  bool waitFor(Pred done, double seconds) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, std::chrono::duration<double>(seconds), done);
  }
  std::mutex& mutex() { return mutex_; }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
};

// A saved map of the shipped features (launch/config/features.yaml), two states.
std::string writeMap() {
  const std::string path = "/tmp/topo_em_zero_copy_" + std::to_string(getpid()) + ".yaml";
  std::ofstream(path) << "format: topo_em_map\nversion: 1\n"
                         "feature_names: [laser_range_std, laser_capped_ratio, laser_centroid_distance]\n"
                         "feature_units: [m, '1', m]\nentropy_mode: normalized\nstamp: 1.0\n"
                         "report: {observations_used: 200, em_iterations: 5, log_likelihood: -100, delta: 0.01, "
                         "converged: true}\n"
                         "states:\n"
                         "  - {id: 0, weight: 0.5, observation_count: 100, entropy: 1, mean: [0.2, 0.0, 0.5], "
                         "covariance: [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.05]]}\n"
                         "  - {id: 1, weight: 0.5, observation_count: 100, entropy: 1, mean: [2.0, 0.3, 2.0], "
                         "covariance: [[0.2, 0, 0], [0, 0.02, 0], [0, 0, 0.3]]}\n"
                         "transitions: [[0.9, 0.1], [0.1, 0.9]]\n";
  return path;
}

sensor_msgs::LaserScanConstPtr halfTurnScan(const ros::Time& stamp, double range) {
  const sensor_msgs::LaserScanPtr scan = boost::make_shared<sensor_msgs::LaserScan>();
  scan->header.stamp = stamp;
  scan->header.frame_id = "laser";
  scan->angle_min = -M_PI / 2;
  scan->angle_max = M_PI / 2;
  scan->angle_increment = M_PI / 180;
  scan->range_min = 0.05f;
  scan->range_max = 30.0f;
  scan->ranges.assign(181, static_cast<float>(range));
  for (std::size_t k = 0; k < scan->ranges.size(); k += 7) scan->ranges[k] = static_cast<float>(1.5 * range);
  return scan;
}

TEST(ZeroCopy, TheNodeletsHandTheirMessagesOnWithoutSerialising) {
  const std::string repo = repoDir();
  const std::string map = writeMap();
  rosparamLoadFile(repo + "/launch/config/features.yaml", "/topo_features");
  rosparamLoadFile(repo + "/launch/config/mapper.yaml", "/topo_mapper");
  rosparamLoadFile(repo + "/launch/config/localizer.yaml", "/topo_localizer");
  ros::param::set("/topo_mapper/map_file", map);  // published (latched) at the first Observation
  ros::param::set("/topo_mapper/load_map_on_start", true);
  ros::param::set("/topo_localizer/map_file", map);  // a State for every Observation from the start

  // This test's subscribers on their own queue and thread, away from the manager's pool.
  Receiver receiver;
  Seen observations, states, maps, by_value, by_pointer;
  ros::NodeHandle own;
  ros::CallbackQueue queue;
  own.setCallbackQueue(&queue);
  const auto sub = [&](const std::string& topic, auto* type_tag, Seen* seen) {
    using M = std::remove_pointer_t<decltype(type_tag)>;
    return own.subscribe<M>(topic, 1000, [&receiver, seen](const boost::shared_ptr<const M>& m) {
      receiver.on<M>(m, seen);
    });
  };
  const ros::Subscriber obs_sub = sub("observation", static_cast<topo_em::Observation*>(nullptr), &observations);
  const ros::Subscriber state_sub = sub("state", static_cast<topo_em::State*>(nullptr), &states);
  const ros::Subscriber map_sub = sub("topo_map", static_cast<topo_em::TopoMap*>(nullptr), &maps);
  using sensor_msgs::LaserScan;  // a message with a header, as the control
  const ros::Subscriber value_sub = sub("control_by_value", static_cast<LaserScan*>(nullptr), &by_value);
  const ros::Subscriber pointer_sub = sub("control_by_pointer", static_cast<LaserScan*>(nullptr), &by_pointer);
  ros::AsyncSpinner spinner(1, &queue);
  spinner.start();

  nodelet::Loader manager(false);
  for (const auto& n : {std::make_pair("/topo_features", "topo_em/features"),
                        std::make_pair("/topo_mapper", "topo_em/mapper"),
                        std::make_pair("/topo_localizer", "topo_em/localizer")}) {
    ASSERT_TRUE(manager.load(n.first, n.second, {}, {})) << n.second;
  }
  ros::NodeHandle nh;
  ros::Publisher scan_pub = nh.advertise<sensor_msgs::LaserScan>("scan", 100);
  ros::Publisher value_pub = own.advertise<LaserScan>("control_by_value", 10);
  ros::Publisher pointer_pub = own.advertise<LaserScan>("control_by_pointer", 10);
  const Clock::time_point until = Clock::now() + std::chrono::seconds(10);
  while ((scan_pub.getNumSubscribers() == 0 || obs_sub.getNumPublishers() == 0 || state_sub.getNumPublishers() == 0 ||
          map_sub.getNumPublishers() == 0 || value_sub.getNumPublishers() == 0 ||
          pointer_sub.getNumPublishers() == 0) &&
         Clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GT(scan_pub.getNumSubscribers(), 0u);
  ASSERT_GT(state_sub.getNumPublishers(), 0u);

  // Control, in this process: 3 scans published by value arrive renumbered (seq 0, 1, 2), 3
  // published as pointers keep seq 0.
  for (int k = 0; k < 3; ++k) {
    value_pub.publish(*halfTurnScan(ros::Time(1.0 + k), 1.0));
    pointer_pub.publish(halfTurnScan(ros::Time(1.0 + k), 1.0));
  }

  // 4 s of scans at 10 Hz, one Observation each (min_publish_interval 0.1 s), the range changing
  // once so both states are visited; one at a time, so no queue overflows.
  const ros::Time t0(1000.0);
  for (int k = 0; k < 40; ++k) {
    const std::size_t before = [&] {
      std::lock_guard<std::mutex> lock(receiver.mutex());
      return observations.messages;
    }();
    scan_pub.publish(halfTurnScan(t0 + ros::Duration(0.1 * k), k < 20 ? 2.0 : 6.0));
    receiver.waitFor([&] { return observations.messages > before; }, 2.0);
  }
  // Two more maps: the mapper publishes one per ~load_map (its first came at the first
  // Observation), and a by-value publish would renumber the second and third.
  for (int k = 0; k < 2; ++k) {
    topo_em::LoadMap load;
    EXPECT_TRUE(ros::service::call("/topo_mapper/load_map", load)) << "load_map not callable";
    EXPECT_TRUE(load.response.success) << load.response.message;
  }
  const bool done = receiver.waitFor(
      [&] { return by_value.messages >= 3 && by_pointer.messages >= 3 && maps.messages >= 3 && states.messages >= 30; },
      10.0);
  spinner.stop();  // no callback runs after this: the counts are final
  EXPECT_TRUE(done) << observations.messages << " Observations, " << states.messages << " States, " << maps.messages
                    << " TopoMaps, " << by_value.messages << " + " << by_pointer.messages << " control messages";
  EXPECT_EQ(by_value.messages, 3u);
  EXPECT_EQ(by_value.renumbered, 2u) << "this roscpp no longer renumbers serialised messages: the test cannot tell";
  EXPECT_EQ(by_pointer.messages, 3u);
  EXPECT_EQ(by_pointer.renumbered, 0u) << "this roscpp renumbers messages published as pointers: the test cannot tell";
  EXPECT_GE(observations.messages, 35u);
  EXPECT_EQ(observations.renumbered, 0u) << "the features nodelet publishes Observations by value";
  EXPECT_GE(states.messages, 30u);
  EXPECT_EQ(states.renumbered, 0u) << "the localizer publishes States by value";
  EXPECT_GE(maps.messages, 3u);
  EXPECT_EQ(maps.renumbered, 0u) << "the mapper publishes TopoMaps by value";
  std::remove(map.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "topo_em_zero_copy_test");
  ros::NodeHandle nh;  // starts the node
  const int rc = RUN_ALL_TESTS();
  // Exit without unloading: the mapper's destructor would wait for a re-fit in progress.
  std::_Exit(rc);
}

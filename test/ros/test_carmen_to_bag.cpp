// carmen_to_bag on hand-written logs, read back with rosbag::View (no master needed), on the
// Intel log with its labels and on every shared CARMEN log where the shared data is present.
#ifndef TOPO_EM_NO_MAIN
#define TOPO_EM_NO_MAIN
#endif
// One translation unit with the tool: its conversion has no header of its own.
#include "../../src/tools/carmen_to_bag.cpp"

#include <cstdio>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../shared_data.h"
#include <rosbag/view.h>
#include <unistd.h>

using topo_em::tools::CarmenToBagOptions;
using topo_em::tools::CarmenToBagReport;
using topo_em::tools::CarmenToBagStatus;
using topo_em::tools::convertCarmenToBag;

namespace {

const double kPiTest = 3.14159265358979323846;

std::string tempPath(const std::string& suffix) {
  char path[] = "/tmp/topo_em_carmen_to_bag_XXXXXX";
  const int fd = mkstemp(path);
  if (fd >= 0) close(fd);
  std::remove(path);
  return std::string(path) + suffix;
}

std::string flaser(int n, double first_range, double last_range, double ts) {
  std::ostringstream s;
  s << "FLASER " << n;
  for (int i = 0; i < n; ++i) s << " " << (i + 1 == n ? last_range : first_range + 0.01 * i);
  s << " 5.0 6.0 0.25 1.5 2.5 0.5 " << ts << " host " << ts;
  return s.str();
}

template <typename M>
std::vector<M> readTopic(const std::string& bag_path, const std::string& topic, std::vector<ros::Time>* times) {
  rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
  rosbag::View view(bag, rosbag::TopicQuery(topic));
  std::vector<M> out;
  for (const rosbag::MessageInstance& m : view) {
    typename M::ConstPtr p = m.instantiate<M>();
    if (!p) continue;
    out.push_back(*p);
    if (times) times->push_back(m.getTime());
  }
  return out;
}

class CarmenToBagTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::Time::init();
    log_ = tempPath(".log");
    labels_ = tempPath(".csv");
    bag_ = tempPath(".bag");
  }
  void TearDown() override {
    std::remove(log_.c_str());
    std::remove(labels_.c_str());
    std::remove(bag_.c_str());
  }
  // The fixture's log, labels and bag.
  CarmenToBagOptions fixtureOptions() const {
    CarmenToBagOptions o;
    o.log_path = log_;
    o.bag_path = bag_;
    o.labels_path = labels_;
    return o;
  }
  std::string log_, labels_, bag_;
};

TEST_F(CarmenToBagTest, SyntheticLogRoundTrip) {
  {
    std::ofstream out(log_);
    out << "# a comment\n"                                                 // line 1
        << "PARAM robot_front_laser_max 50.0 nohost 0\n"                   // line 2
        << "PARAM robot_frontlaser_offset 0.1 nohost 0\n"                  // line 3
        << "ODOM 1.0 2.0 0.5 0.3 0.2 0 10.0 host 10.0\n"                   // line 4
        << flaser(180, 1.0, 81.9, 10.5) << "\n"                            // line 5
        << "FLASER 3 1.0 2.0\n"                                            // line 6: malformed
        << flaser(180, 2.0, 3.0, 10.5) << "\n"                             // line 7: duplicate stamp
        << flaser(180, 3.0, 4.0, 0.0) << "\n"                              // line 8: zero stamp
        << "ODOM 1.0 2.0 0.5 0.3 0.2 0 12.0 host 12.0\n";                  // line 9
  }
  {
    std::ofstream out(labels_);
    out << "scan_index,timestamp,label\n"
        << "0,10.5,room\n"
        << "2,0.0,corridor\n"
        << "7,0.0,room\n"     // no such scan
        << "x,0.0,room\n";    // not an index
  }
  const CarmenToBagOptions options = fixtureOptions();
  CarmenToBagReport report;
  std::string error;
  ASSERT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kOk) << error;

  ASSERT_EQ(report.malformed.size(), 1u);
  EXPECT_EQ(report.malformed[0].first, 6u);
  EXPECT_NE(report.malformed[0].second.find("FLASER"), std::string::npos) << report.malformed[0].second;
  // 3 of 5 stamps usable: the repeated and the zero scan stamps go evenly between 10.5 and 12.
  EXPECT_FALSE(report.stamps.synthesised);
  EXPECT_EQ(report.stamps.lasers.kept, 1u);
  EXPECT_EQ(report.stamps.lasers.duplicates, 1u);
  EXPECT_EQ(report.stamps.lasers.invalid, 1u);
  EXPECT_EQ(report.stamps.lasers.interpolated, 2u);
  EXPECT_EQ(report.stamps.odometry.kept, 2u);
  EXPECT_EQ(report.bad_stamps, 0u);
  EXPECT_EQ(report.label_rows, 4u);
  EXPECT_EQ(report.bad_label_rows.size(), 2u);
  EXPECT_EQ(report.messages["/scan"], 3u);
  EXPECT_EQ(report.messages["/odom"], 2u);
  EXPECT_EQ(report.messages["/tf"], 5u);
  EXPECT_EQ(report.messages["/place_label"], 2u);

  std::vector<ros::Time> times;
  const auto scans = readTopic<sensor_msgs::LaserScan>(bag_, "/scan", &times);
  ASSERT_EQ(scans.size(), 3u);
  const double expected_stamps[] = {10.5, 11.0, 11.5};
  for (std::size_t k = 0; k < 3; ++k) {
    const sensor_msgs::LaserScan& s = scans[k];
    EXPECT_NEAR(s.header.stamp.toSec(), expected_stamps[k], 1e-9) << k;
    EXPECT_EQ(times[k], s.header.stamp);
    if (k > 0) {
      EXPECT_GT(s.header.stamp, scans[k - 1].header.stamp);
    }
    EXPECT_EQ(s.header.frame_id, "laser");
    ASSERT_EQ(s.ranges.size(), 180u);
    // n = 180: CARMEN's 1 degree steps from -pi/2, stopping one step short of +pi/2.
    EXPECT_NEAR(s.angle_min, -kPiTest / 2, 1e-6);
    EXPECT_NEAR(s.angle_increment, kPiTest / 180, 1e-7);
    EXPECT_NEAR(s.angle_max, -kPiTest / 2 + 179 * kPiTest / 180, 1e-5);
    EXPECT_FLOAT_EQ(s.range_max, 50.0f);  // PARAM robot_front_laser_max
    EXPECT_FLOAT_EQ(s.range_min, 0.0f);
  }
  EXPECT_FLOAT_EQ(scans[0].ranges[0], 1.0f);
  EXPECT_FLOAT_EQ(scans[0].ranges[100], 2.0f);
  EXPECT_FLOAT_EQ(scans[0].ranges[179], 81.9f);  // no-return code kept, above range_max
  EXPECT_FLOAT_EQ(scans[1].ranges[0], 2.0f);
  EXPECT_FLOAT_EQ(scans[2].ranges[179], 4.0f);

  const auto odom = readTopic<nav_msgs::Odometry>(bag_, "/odom", nullptr);
  ASSERT_EQ(odom.size(), 2u);
  EXPECT_DOUBLE_EQ(odom[0].header.stamp.toSec(), 10.0);
  EXPECT_DOUBLE_EQ(odom[1].header.stamp.toSec(), 12.0);
  EXPECT_EQ(odom[0].header.frame_id, "odom");
  EXPECT_EQ(odom[0].child_frame_id, "base_link");
  EXPECT_DOUBLE_EQ(odom[0].pose.pose.position.x, 1.0);
  EXPECT_DOUBLE_EQ(odom[0].pose.pose.position.y, 2.0);
  EXPECT_NEAR(odom[0].pose.pose.orientation.z, std::sin(0.25), 1e-12);
  EXPECT_NEAR(odom[0].pose.pose.orientation.w, std::cos(0.25), 1e-12);
  EXPECT_DOUBLE_EQ(odom[0].twist.twist.linear.x, 0.3);
  EXPECT_DOUBLE_EQ(odom[0].twist.twist.angular.z, 0.2);

  const auto truth = readTopic<geometry_msgs::PoseStamped>(bag_, "/ground_truth_pose", nullptr);
  ASSERT_EQ(truth.size(), 3u);
  EXPECT_EQ(truth[0].header.frame_id, "map");
  EXPECT_DOUBLE_EQ(truth[0].pose.position.x, 5.0);
  EXPECT_DOUBLE_EQ(truth[0].pose.position.y, 6.0);
  EXPECT_NEAR(truth[0].pose.orientation.z, std::sin(0.125), 1e-12);

  const auto tf = readTopic<tf2_msgs::TFMessage>(bag_, "/tf", nullptr);
  ASSERT_EQ(tf.size(), 5u);
  int from_laser = 0;
  for (const auto& m : tf) {
    ASSERT_EQ(m.transforms.size(), 1u);
    EXPECT_EQ(m.transforms[0].header.frame_id, "odom");
    EXPECT_EQ(m.transforms[0].child_frame_id, "base_link");
    if (m.transforms[0].transform.translation.x == 1.5) {  // FLASER odom_x
      ++from_laser;
      EXPECT_DOUBLE_EQ(m.transforms[0].transform.translation.y, 2.5);
    }
  }
  EXPECT_EQ(from_laser, 3);

  const auto tf_static = readTopic<tf2_msgs::TFMessage>(bag_, "/tf_static", nullptr);
  ASSERT_EQ(tf_static.size(), 1u);
  ASSERT_EQ(tf_static[0].transforms.size(), 1u);
  EXPECT_EQ(tf_static[0].transforms[0].header.frame_id, "base_link");
  EXPECT_EQ(tf_static[0].transforms[0].child_frame_id, "laser");
  EXPECT_DOUBLE_EQ(tf_static[0].transforms[0].transform.translation.x, 0.1);

  const auto labels = readTopic<topo_em::PlaceLabel>(bag_, "/place_label", nullptr);
  ASSERT_EQ(labels.size(), 2u);
  EXPECT_EQ(labels[0].label, "room");
  EXPECT_EQ(labels[0].header.stamp, scans[0].header.stamp);
  EXPECT_EQ(labels[1].label, "corridor");
  EXPECT_EQ(labels[1].header.stamp, scans[2].header.stamp);

  std::ostringstream printed;
  topo_em::tools::printReport(report, printed);
  EXPECT_NE(printed.str().find("line 6: "), std::string::npos) << printed.str();
  EXPECT_NE(printed.str().find("/scan=3 "), std::string::npos) << printed.str();
  EXPECT_NE(printed.str().find("carmen_to_bag: stamps kept: 5 records; kept 3, interpolated 2"), std::string::npos)
      << printed.str();
  EXPECT_NE(printed.str().find("malformed_lines=1 stamps=kept stamps_kept=3 stamps_interpolated=2 "
                               "stamps_extrapolated=0 stamps_synthesised=0 bad_stamps=0"),
            std::string::npos)
      << printed.str();
}

// Mostly unusable stamps (0, negative; 1 valid of 3): all synthesised, no record dropped. ODOM j
// at (j + 1) / 6.4 Hz (2 ODOM per scan: an odometry stream), the scan halfway from 0 to the first.
std::string robotLaser(int which, double range, double ts) {
  std::ostringstream s;
  s << "ROBOTLASER" << which << " 0 -1.5708 3.14159 0.0174533 81.9 0.01 0 3 " << range << " " << range << " "
    << range << " 0 5.0 6.0 0.25 5.0 6.0 0.25 0 0 0 0 0 " << ts << " host " << ts;
  return s.str();
}

// The front laser is offline --carmen's: FLASER (a log's ROBOTLASER1 beside it is the same laser
// again, skipped), or ROBOTLASER1 alone; ROBOTLASER2 is the rear laser. Labels index /scan.
TEST_F(CarmenToBagTest, FrontAndRearRobotLasers) {
  {
    std::ofstream out(log_);
    for (int k = 0; k < 4; ++k)
      out << flaser(180, 3.0, 3.0, 10.0 + k) << "\n"
          << robotLaser(1, 5.0, 10.2 + k) << "\n"
          << robotLaser(2, 9.0, 10.4 + k) << "\n";
  }
  {
    std::ofstream out(labels_);
    out << "scan_index,timestamp,label\n3,13.0,room\n";
  }
  const CarmenToBagOptions options = fixtureOptions();
  CarmenToBagReport report;
  std::string error;
  ASSERT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kOk) << error;
  EXPECT_EQ(report.messages["/scan"], 4u);
  EXPECT_EQ(report.messages["/rear_scan"], 4u);
  EXPECT_EQ(report.front_duplicates_skipped, 4u);
  for (const auto& s : readTopic<sensor_msgs::LaserScan>(bag_, "/scan", nullptr)) {
    EXPECT_EQ(s.header.frame_id, "laser");
    EXPECT_FLOAT_EQ(s.ranges.front(), 3.0f);  // the FLASER records
  }
  for (const auto& s : readTopic<sensor_msgs::LaserScan>(bag_, "/rear_scan", nullptr)) {
    EXPECT_EQ(s.header.frame_id, "rear_laser");
    EXPECT_FLOAT_EQ(s.ranges.front(), 9.0f);
  }
  const auto labels = readTopic<topo_em::PlaceLabel>(bag_, "/place_label", nullptr);
  ASSERT_EQ(labels.size(), 1u);
  EXPECT_NEAR(labels[0].header.stamp.toSec(), 13.0, 1e-6);  // the 4th FLASER scan

  // Without FLASER, ROBOTLASER1 is the front laser and the labels index it.
  {
    std::ofstream out(log_);
    for (int k = 0; k < 4; ++k) out << robotLaser(1, 5.0, 10.2 + k) << "\n" << robotLaser(2, 9.0, 10.4 + k) << "\n";
  }
  CarmenToBagReport alone;
  ASSERT_EQ(convertCarmenToBag(options, &alone, &error), CarmenToBagStatus::kOk) << error;
  EXPECT_EQ(alone.messages["/scan"], 4u);
  EXPECT_EQ(alone.messages["/rear_scan"], 4u);
  EXPECT_EQ(alone.front_duplicates_skipped, 0u);
  const auto front = readTopic<sensor_msgs::LaserScan>(bag_, "/scan", nullptr);
  ASSERT_EQ(front.size(), 4u);
  EXPECT_FLOAT_EQ(front[0].ranges.front(), 5.0f);
  const auto alone_labels = readTopic<topo_em::PlaceLabel>(bag_, "/place_label", nullptr);
  ASSERT_EQ(alone_labels.size(), 1u);
  EXPECT_NEAR(alone_labels[0].header.stamp.toSec(), 13.2, 1e-6);
}

TEST_F(CarmenToBagTest, ZeroAndNegativeStampsAreSynthesised) {
  {
    std::ofstream out(log_);
    out << flaser(181, 1.0, 1.0, 0.0) << "\n"
        << "ODOM 0 0 0 0 0 0 -1.0 host -1.0\n"
        << "ODOM 0 0 0 0 0 0 3.0 host 3.0\n";
  }
  CarmenToBagOptions options;
  options.log_path = log_;
  options.bag_path = bag_;
  CarmenToBagReport report;
  std::string error;
  ASSERT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kOk) << error;
  EXPECT_EQ(report.bad_stamps, 0u);
  EXPECT_TRUE(report.stamps.synthesised);
  EXPECT_EQ(report.stamps.total().synthesised, 3u);
  const auto scans = readTopic<sensor_msgs::LaserScan>(bag_, "/scan", nullptr);
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_NEAR(scans[0].header.stamp.toSec(), (1.0 / 6.4 - 1e-6) / 2 + 1e-6, 1e-9);
  EXPECT_FLOAT_EQ(scans[0].range_max, 81.0f);  // no PARAM: the default
  // n = 181: 1 degree steps over both ends.
  EXPECT_NEAR(scans[0].angle_max, kPiTest / 2, 1e-5);
  const auto odom = readTopic<nav_msgs::Odometry>(bag_, "/odom", nullptr);
  ASSERT_EQ(odom.size(), 2u);
  EXPECT_EQ(odom[0].header.stamp, ros::Time(0.15625));
  EXPECT_EQ(odom[1].header.stamp, ros::Time(0.3125));
  std::ostringstream printed;
  topo_em::tools::printReport(report, printed);
  EXPECT_NE(printed.str().find("stamps synthesised: 3 records"), std::string::npos) << printed.str();
  EXPECT_NE(printed.str().find("clock: odometry records at 6.4 Hz"), std::string::npos) << printed.str();

  options.stamps.odometry_rate = 0.0;
  EXPECT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kBadArguments);
  EXPECT_NE(error.find("odometry_rate"), std::string::npos) << error;
}

TEST_F(CarmenToBagTest, UnreadableInputs) {
  CarmenToBagOptions options;
  options.log_path = log_ + ".missing";
  options.bag_path = bag_;
  CarmenToBagReport report;
  std::string error;
  EXPECT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kUnreadableInput);
  EXPECT_NE(error.find("cannot open"), std::string::npos) << error;

  std::ofstream(log_) << flaser(180, 1.0, 1.0, 1.0) << "\n";
  std::ofstream(labels_) << "index,name\n0,room\n";
  options.log_path = log_;
  options.labels_path = labels_;
  error.clear();
  EXPECT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kUnreadableInput);
  EXPECT_NE(error.find("scan_index"), std::string::npos) << error;

  options.labels_path.clear();
  options.bag_path = "/nonexistent_dir_topo_em/out.bag";
  error.clear();
  EXPECT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kUnreadableInput);
  EXPECT_FALSE(error.empty());
}

TEST_F(CarmenToBagTest, IntelLogWithLabels) {
  const std::string dir = topo_em::test::sharedDataDir() + "/carmen";
  CarmenToBagOptions options;
  options.log_path = dir + "/intel-corrected.log.gz";
  options.labels_path = dir + "/intel_scan_labels.csv";
  options.bag_path = bag_;
  if (!std::ifstream(options.log_path) || !std::ifstream(options.labels_path))
    GTEST_SKIP() << "no Intel log or labels under " << dir << " (set TOPO_EM_DATA_DIR)";
  CarmenToBagReport report;
  std::string error;
  ASSERT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kOk) << error;
  EXPECT_TRUE(report.malformed.empty());
  EXPECT_EQ(report.bad_label_rows.size(), 0u);
  EXPECT_FALSE(report.stamps.synthesised);
  EXPECT_EQ(report.messages["/scan"], 910u);
  EXPECT_EQ(report.messages["/place_label"], 910u);

  std::vector<ros::Time> times;
  const auto scans = readTopic<sensor_msgs::LaserScan>(bag_, "/scan", &times);
  ASSERT_EQ(scans.size(), 910u);
  for (std::size_t k = 1; k < scans.size(); ++k) ASSERT_GT(scans[k].header.stamp, scans[k - 1].header.stamp) << k;
  const auto labels = readTopic<topo_em::PlaceLabel>(bag_, "/place_label", nullptr);
  ASSERT_EQ(labels.size(), 910u);
  // README counts: corridor 673 / room 205 / doorway 32.
  std::map<std::string, int> counts;
  for (const auto& l : labels) ++counts[l.label];
  EXPECT_EQ(counts["corridor"], 673);
  EXPECT_EQ(counts["room"], 205);
  EXPECT_EQ(counts["doorway"], 32);
  // Scan 0 of the CSV is at 32.9068 s, the first FLASER's stamp, kept as logged.
  EXPECT_EQ(scans[0].header.stamp, ros::Time(32.9068));
  for (std::size_t k = 0; k < labels.size(); ++k) ASSERT_EQ(labels[k].header.stamp, scans[k].header.stamp) << k;
}

template <typename M>
void expectStrictlyIncreasing(const std::string& bag_path, const std::string& topic, std::vector<ros::Time>* stamps) {
  std::vector<ros::Time> times;
  const auto msgs = readTopic<M>(bag_path, topic, &times);
  for (std::size_t k = 0; k < times.size(); ++k) {
    if (k > 0) {
      ASSERT_GT(times[k], times[k - 1]) << topic << " message " << k;
    }
    ASSERT_FALSE(times[k].isZero()) << topic << " message " << k;
  }
  if (stamps) *stamps = times;
}

// Issue 8: every shared log converts; each topic is strictly increasing; one message per record;
// each scan lies, in time, between the ODOM records around it in the file.
TEST_F(CarmenToBagTest, EveryLogConverts) {
  const std::string dir = topo_em::test::sharedDataDir() + "/carmen";
  const char* const names[] = {"acapulco", "aces",  "belgioioso", "csail",  "edmonton", "fhw",
                               "freiburg-101", "infinite-corridor", "intel", "orebro", "seattle"};
  if (!std::ifstream(dir + "/intel-corrected.log.gz")) GTEST_SKIP() << "no CARMEN logs under " << dir << " (set TOPO_EM_DATA_DIR)";
  const std::set<std::string> synthesised{"belgioioso", "csail", "infinite-corridor", "orebro"};
  for (const std::string name : names) {
    SCOPED_TRACE(name);
    CarmenToBagOptions options;
    options.log_path = dir + "/" + name + "-corrected.log.gz";
    options.bag_path = bag_;
    CarmenToBagReport report;
    std::string error;
    ASSERT_EQ(convertCarmenToBag(options, &report, &error), CarmenToBagStatus::kOk) << error;
    topo_em::io::CarmenLog log;
    ASSERT_TRUE(topo_em::io::readCarmenLog(options.log_path, &log, &error)) << error;
    ASSERT_TRUE(log.sonars.empty());  // none of these logs has sonar
    std::size_t flaser = 0;
    for (const auto& l : log.lasers) flaser += l.tag == "FLASER";
    ASSERT_EQ(flaser, log.lasers.size());  // and no other laser

    EXPECT_EQ(report.stamps.synthesised, synthesised.count(name) == 1) << report.stamps.summary();
    EXPECT_EQ(report.bad_stamps, 0u);
    EXPECT_TRUE(report.malformed.empty());
    EXPECT_EQ(report.messages["/scan"], flaser);
    EXPECT_EQ(report.messages["/ground_truth_pose"], flaser);
    EXPECT_EQ(report.messages["/odom"], log.odometry.size());
    EXPECT_EQ(report.messages["/tf"], flaser + log.odometry.size());

    std::vector<ros::Time> scan_times, odom_times;
    expectStrictlyIncreasing<sensor_msgs::LaserScan>(bag_, "/scan", &scan_times);
    expectStrictlyIncreasing<nav_msgs::Odometry>(bag_, "/odom", &odom_times);
    expectStrictlyIncreasing<tf2_msgs::TFMessage>(bag_, "/tf", nullptr);
    expectStrictlyIncreasing<geometry_msgs::PoseStamped>(bag_, "/ground_truth_pose", nullptr);
    ASSERT_EQ(scan_times.size(), flaser);
    ASSERT_EQ(odom_times.size(), log.odometry.size());
    std::size_t next_odom = 0;  // first ODOM after scan k in the file
    for (std::size_t k = 0; k < flaser; ++k) {
      while (next_odom < log.odometry.size() && log.odometry_lines[next_odom] < log.laser_lines[k]) ++next_odom;
      if (next_odom > 0) {
        ASSERT_LT(odom_times[next_odom - 1], scan_times[k]) << "scan " << k;
      }
      if (next_odom < log.odometry.size()) {
        ASSERT_GT(odom_times[next_odom], scan_times[k]) << "scan " << k;
      }
    }
    std::ostringstream printed;
    topo_em::tools::printReport(report, printed);
    EXPECT_NE(printed.str().find(synthesised.count(name) ? "carmen_to_bag: stamps synthesised: "
                                                         : "carmen_to_bag: stamps kept: "),
              std::string::npos)
        << printed.str();
  }
}

}  // namespace

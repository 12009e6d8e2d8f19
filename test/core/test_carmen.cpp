// CARMEN line parser and log file reader on hand-written lines of the documented formats.
#include "topo_em/core/carmen.h"
#include "topo_em/io/carmen_file.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

namespace topo_em {
namespace core {
namespace {

constexpr double kPi = 3.14159265358979323846;

template <typename T>
const T& as(const CarmenParseResult& r) {
  return std::get<T>(r.record);
}

TEST(CarmenLine, Flaser) {
  const CarmenParseResult r = parseCarmenLine("FLASER 3 1.5 2.25 81.91 0.5 -0.6 0.7 0.1 0.2 -0.3 12.5 pippo 12.75\r");
  ASSERT_TRUE(r.ok) << r.error;
  const CarmenLaser& l = as<CarmenLaser>(r);
  EXPECT_EQ(l.tag, "FLASER");
  ASSERT_EQ(l.ranges.size(), 3u);
  EXPECT_EQ(l.ranges[2], 81.91);
  EXPECT_EQ(l.pose.y, -0.6);
  EXPECT_EQ(l.odom_pose.theta, -0.3);
  EXPECT_EQ(l.timestamp, 12.5);
  EXPECT_EQ(l.host, "pippo");
  EXPECT_FALSE(l.has_config);
  EXPECT_EQ(as<CarmenLaser>(parseCarmenLine("RLASER 1 2 0 0 0 0 0 0 1 h 1")).tag, "RLASER");
}

TEST(CarmenLine, MalformedLinesSayWhy) {
  const char* too_short = "FLASER 3 1.5 2.25 81.91 0.5 -0.6 0.7 0.1 0.2 -0.3 12.5 pippo";
  CarmenParseResult r = parseCarmenLine(too_short);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("expected 14 tokens"), std::string::npos) << r.error;
  r = parseCarmenLine("FLASER 3 1.5 2.2x 81.91 0.5 -0.6 0.7 0.1 0.2 -0.3 12.5 pippo 12.75");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("not a finite number: '2.2x'"), std::string::npos) << r.error;
  r = parseCarmenLine("FLASER 3 1.5 nan 81.91 0.5 -0.6 0.7 0.1 0.2 -0.3 12.5 pippo 12.75");
  EXPECT_FALSE(r.ok);
  r = parseCarmenLine("FLASER 3 1.5 inf 81.91 0.5 -0.6 0.7 0.1 0.2 -0.3 12.5 pippo 12.75");
  EXPECT_FALSE(r.ok);
  r = parseCarmenLine("FLASER -3 1 2 3 4 5 6 7 8");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("negative"), std::string::npos) << r.error;
  r = parseCarmenLine("FLASER 3.5 1 2 3");
  EXPECT_FALSE(r.ok);
  r = parseCarmenLine("FLASER 99999999 1 2 3");
  EXPECT_FALSE(r.ok);
  r = parseCarmenLine("FLASER");
  EXPECT_FALSE(r.ok);
  r = parseCarmenLine("ODOM 1 2 3 4 5 6 7 host");
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.error.rfind("ODOM: ", 0), 0u) << r.error;
}

TEST(CarmenLine, Odom) {
  const CarmenParseResult r = parseCarmenLine("ODOM 1.5 -2 0.25 0.3 -0.1 0 100.5 robot 100.6");
  ASSERT_TRUE(r.ok) << r.error;
  const CarmenOdom& o = as<CarmenOdom>(r);
  EXPECT_EQ(o.pose.x, 1.5);
  EXPECT_EQ(o.pose.theta, 0.25);
  EXPECT_EQ(o.tv, 0.3);
  EXPECT_EQ(o.rv, -0.1);
  EXPECT_EQ(o.timestamp, 100.5);
  EXPECT_EQ(o.host, "robot");
  // Real logs hold corrupted subnormal stamps: odd, but finite numbers.
  EXPECT_TRUE(parseCarmenLine("ODOM 0 0 0 0 0 0 9.53173e-312 pippo 0").ok);
  EXPECT_FALSE(parseCarmenLine("ODOM 0 0 0 0 0 0 1e999 pippo 0").ok);
}

TEST(CarmenLine, ParamForms) {
  // Old logs: name value host ts.
  CarmenParseResult r = parseCarmenLine("PARAM robot_front_laser_max 80.99 nohost 0");
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(as<CarmenParam>(r).name, "robot_front_laser_max");
  EXPECT_EQ(as<CarmenParam>(r).value, "80.99");
  // CARMEN logger: name value ipc_ts host logger_ts.
  r = parseCarmenLine("PARAM robot_use_sonar off 1134863807.658993 b21 1134863807.658989");
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(as<CarmenParam>(r).value, "off");
  // A value of several words.
  r = parseCarmenLine("PARAM robot_name my big robot nohost 0");
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(as<CarmenParam>(r).value, "my big robot");
  // Bare form of the header line.
  r = parseCarmenLine("PARAM a b");
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(as<CarmenParam>(r).value, "b");
  EXPECT_FALSE(parseCarmenLine("PARAM lonely").ok);
}

TEST(CarmenLine, RobotLaser) {
  const std::string line =
      "ROBOTLASER1 0 -1.5708 3.14159 0.0174533 81.9 0.01 0 3 1.0 2.0 3.0 2 10 20 "
      "0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9 1.0 1.1 55.5 host 55.6";
  const CarmenParseResult r = parseCarmenLine(line);
  ASSERT_TRUE(r.ok) << r.error;
  const CarmenLaser& l = as<CarmenLaser>(r);
  EXPECT_TRUE(l.has_config);
  EXPECT_EQ(l.start_angle, -1.5708);
  EXPECT_EQ(l.angular_resolution, 0.0174533);
  EXPECT_EQ(l.maximum_range, 81.9);
  ASSERT_EQ(l.ranges.size(), 3u);
  ASSERT_EQ(l.remissions.size(), 2u);
  EXPECT_EQ(l.remissions[1], 20.0);
  EXPECT_EQ(l.pose.x, 0.1);
  EXPECT_EQ(l.odom_pose.theta, 0.6);
  EXPECT_EQ(l.tv, 0.7);
  EXPECT_EQ(l.turn_axis, 1.1);
  EXPECT_EQ(l.timestamp, 55.5);
  const CarmenScanGeometry g = carmenScanGeometry(l);
  EXPECT_EQ(g.angle_min, -1.5708);
  EXPECT_EQ(g.angle_increment, 0.0174533);
  CarmenScan scan;
  toScanView(l, 0.1, 50.0, &scan);
  EXPECT_EQ(scan.view.range_max, 81.9);  // the record's own maximum wins
  EXPECT_EQ(scan.view.size, 3u);
  EXPECT_EQ(scan.view.ranges[1], 2.0f);

  EXPECT_FALSE(parseCarmenLine("ROBOTLASER1 0 -1.5708 3.14159 0.0174533 81.9 0.01 0 3 1.0 2.0").ok);
  EXPECT_FALSE(parseCarmenLine(line + " extra").ok);
}

TEST(CarmenLine, Sonar) {
  const CarmenParseResult r =
      parseCarmenLine("SONAR 0.2618 2 1.25 5.00 0.1 0.0 0.0 -0.1 0.05 3.14159 7.0 robot 7.1");
  ASSERT_TRUE(r.ok) << r.error;
  const CarmenSonar& s = as<CarmenSonar>(r);
  EXPECT_EQ(s.cone_angle, 0.2618);
  ASSERT_EQ(s.ranges.size(), 2u);
  EXPECT_EQ(s.ranges[1], 5.0);
  ASSERT_EQ(s.offsets.size(), 2u);
  EXPECT_EQ(s.offsets[1].x, -0.1);
  EXPECT_EQ(s.offsets[1].theta, 3.14159);
  const std::vector<SonarTransducer> ring = carmenSonarRing(s, 0.1, 5.0);
  ASSERT_EQ(ring.size(), 2u);
  EXPECT_EQ(ring[1].yaw, 3.14159);
  EXPECT_EQ(ring[0].aperture, 0.2618);
  EXPECT_EQ(ring[0].max_range, 5.0);
  EXPECT_FALSE(parseCarmenLine("SONAR 0.2618 2 1.25 5.00 0.1 0.0 0.0 7.0 robot 7.1").ok);
}

TEST(CarmenLine, IgnoredLines) {
  for (const char* line : {"", "   ", "# message formats defined: PARAM SYNC ODOM", "#PARAM x 1 nohost 0",
                           "NEFF 30", "NEFF 27.6666 0 pippo 0", "SYNC tag 1 h 1", "TRUEPOS 1 2 3 4 5 6 7 h 8"}) {
    const CarmenParseResult r = parseCarmenLine(line);
    EXPECT_TRUE(r.ok) << line;
    EXPECT_TRUE(std::holds_alternative<CarmenIgnored>(r.record)) << line;
  }
}

TEST(CarmenScanGeometry, FlaserGuessesFollowCarmen) {
  CarmenLaser l;
  for (std::size_t n : {180u, 181u}) {
    l.ranges.assign(n, 1.0);
    const CarmenScanGeometry g = carmenScanGeometry(l);
    EXPECT_DOUBLE_EQ(g.angle_min, -0.5 * kPi);
    EXPECT_DOUBLE_EQ(g.angle_increment, kPi / 180.0);
  }
  for (std::size_t n : {360u, 361u}) {
    l.ranges.assign(n, 1.0);
    EXPECT_DOUBLE_EQ(carmenScanGeometry(l).angle_increment, kPi / 360.0);
  }
  l.ranges.assign(401, 1.0);
  EXPECT_DOUBLE_EQ(carmenScanGeometry(l).angle_increment, kPi / 400.0);
  // 181 beams end exactly at +pi/2: the scan satisfies the LaserScan convention.
  l.ranges.assign(181, 1.0);
  const CarmenScanGeometry g = carmenScanGeometry(l);
  EXPECT_EQ(checkScanGeometry(g.angle_min, 0.5 * kPi, g.angle_increment, 181), ScanGeometryStatus::kOk);
  CarmenScan scan;
  toScanView(l, 0.0, 81.0, &scan);
  EXPECT_EQ(scan.view.range_max, 81.0);
}

class CarmenFile : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/topo_em_carmen_XXXXXX";
    ASSERT_NE(mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override {
    for (const std::string& f : files_) std::remove(f.c_str());
    rmdir(dir_.c_str());
  }
  std::string path(const std::string& name) {
    files_.push_back(dir_ + "/" + name);
    return files_.back();
  }
  const std::string text_ =
      "# CARMEN Logfile\n"
      "PARAM robot_front_laser_max 80.99 nohost 0\n"
      "PARAM robot_use_sonar off nohost 0\n"
      "FLASER 3 1 2 3 0 0 0 0 0 0 1.0 pippo 1.0\n"
      "NEFF 30\n"
      "ODOM 0 0 0 0 0 0 1.1 pippo 1.1\n"
      "FLASER 3 1 2 0 0 0 0 0 0 1.2 pippo 1.2\n"  // a range missing: line 7 malformed
      "FLASER 3 1 2 3 0 0 0 0 0 0 1.3 pippo 1.3";  // no final newline
  std::string dir_;
  std::vector<std::string> files_;
};

void expectContent(const io::CarmenLog& log) {
  EXPECT_EQ(log.lines, 8u);
  EXPECT_EQ(log.lasers.size(), 2u);
  EXPECT_EQ(log.odometry.size(), 1u);
  EXPECT_EQ(log.ignored, 2u);
  ASSERT_EQ(log.errors.size(), 1u);
  EXPECT_EQ(log.errors[0].first, 7u);
  EXPECT_NE(log.errors[0].second.find("FLASER"), std::string::npos);
  EXPECT_EQ(log.paramAsDouble("robot_front_laser_max", 0.0), 80.99);
  EXPECT_EQ(log.paramAsDouble("robot_use_sonar", -1.0), -1.0);  // not a number
  EXPECT_EQ(log.paramAsDouble("absent", 7.0), 7.0);
  EXPECT_EQ(log.lasers[1].timestamp, 1.3);
}

TEST_F(CarmenFile, PlainAndGzipReadTheSame) {
  const std::string plain = path("a.log");
  std::ofstream(plain) << text_;
  const std::string gz = path("a.log.gz");
  gzFile f = gzopen(gz.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, text_.data(), static_cast<unsigned>(text_.size())), static_cast<int>(text_.size()));
  gzclose(f);

  for (const std::string& p : {plain, gz}) {
    io::CarmenLog log;
    std::string error;
    ASSERT_TRUE(io::readCarmenLog(p, &log, &error)) << error;
    expectContent(log);
  }
}

TEST_F(CarmenFile, MissingAndTruncatedFilesFail) {
  io::CarmenLog log;
  std::string error;
  EXPECT_FALSE(io::readCarmenLog(dir_ + "/absent.log", &log, &error));
  EXPECT_NE(error.find("cannot open"), std::string::npos) << error;

  // A gzip stream cut in half: the reader must say so, not return half a log silently.
  std::string big;
  for (int i = 0; i < 2000; ++i) big += "FLASER 3 1 2 3 0 0 0 0 0 0 " + std::to_string(i) + " h " + std::to_string(i) + "\n";
  const std::string whole = path("whole.gz");
  gzFile f = gzopen(whole.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  gzwrite(f, big.data(), static_cast<unsigned>(big.size()));
  gzclose(f);
  std::ifstream in(whole, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = path("cut.gz");
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_FALSE(io::readCarmenLog(cut, &log, &error));
  EXPECT_NE(error.find("read error"), std::string::npos) << error;
  EXPECT_FALSE(io::readCarmenLog(cut, nullptr, nullptr));
}

}  // namespace
}  // namespace core
}  // namespace topo_em

// io::repairCarmenStamps on logs written by the test (read back with readCarmenLog, so the line
// numbers are real), on logs built in code, and on the 11 shared logs where they are present.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "topo_em/io/carmen_file.h"
#include "../shared_data.h"

namespace topo_em {
namespace io {
namespace {

std::string flaser(double ts) {
  std::ostringstream s;
  s.precision(17);
  s << "FLASER 3 1 2 3 0 0 0 0 0 0 " << ts << " host " << ts;
  return s.str();
}

std::string odom(double ts) {
  std::ostringstream s;
  s.precision(17);
  s << "ODOM 0 0 0 0 0 0 " << ts << " host " << ts;
  return s.str();
}

// A record of the file in order: its kind and stamp after the repair.
struct Stamped {
  std::size_t line;
  char kind;  // 'L' laser, 'O' odometry
  double stamp;
};

std::vector<Stamped> inFileOrder(const CarmenLog& log) {
  std::vector<Stamped> out;
  for (std::size_t k = 0; k < log.lasers.size(); ++k) out.push_back({log.laser_lines[k], 'L', log.lasers[k].timestamp});
  for (std::size_t k = 0; k < log.odometry.size(); ++k)
    out.push_back({log.odometry_lines[k], 'O', log.odometry[k].timestamp});
  std::sort(out.begin(), out.end(), [](const Stamped& a, const Stamped& b) { return a.line < b.line; });
  return out;
}

class CarmenStamps : public ::testing::Test {
 protected:
  void SetUp() override {
    char path[] = "/tmp/topo_em_carmen_stamps_XXXXXX";
    const int fd = mkstemp(path);
    ASSERT_GE(fd, 0);
    close(fd);
    path_ = path;
  }
  void TearDown() override { std::remove(path_.c_str()); }

  // Writes the lines, reads them back.
  CarmenLog read(const std::vector<std::string>& lines) {
    {
      std::ofstream out(path_);
      for (const std::string& l : lines) out << l << "\n";
    }
    CarmenLog log;
    std::string error;
    EXPECT_TRUE(readCarmenLog(path_, &log, &error)) << error;
    EXPECT_TRUE(log.errors.empty());
    return log;
  }

  std::string path_;
};

TEST_F(CarmenStamps, ReaderRecordsLineNumbers) {
  const CarmenLog log = read({"# comment", "PARAM robot_use_sonar off host 0", odom(1.0), odom(1.25), flaser(1.375),
                              "NEFF 10", odom(1.5), flaser(1.625), odom(1.75)});
  EXPECT_EQ(log.laser_lines, (std::vector<std::size_t>{5, 8}));
  EXPECT_EQ(log.odometry_lines, (std::vector<std::size_t>{3, 4, 7, 9}));
  EXPECT_TRUE(log.sonar_lines.empty());
}

TEST_F(CarmenStamps, GoodStampsAreKeptExactly) {
  CarmenLog log = read({"# comment", odom(1.0), odom(1.25), flaser(1.375), "NEFF 10", odom(1.5), flaser(1.625),
                        odom(1.75)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(r.interleaved);
  EXPECT_FALSE(r.synthesised);
  EXPECT_DOUBLE_EQ(r.kept_fraction, 1.0);
  EXPECT_EQ(log.lasers[0].timestamp, 1.375);
  EXPECT_EQ(log.lasers[1].timestamp, 1.625);
  const double odometry[] = {1.0, 1.25, 1.5, 1.75};
  for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ(log.odometry[k].timestamp, odometry[k]) << k;
  const CarmenStampCounts t = r.total();
  EXPECT_EQ(t.records, 6u);
  EXPECT_EQ(t.kept, 6u);
  EXPECT_EQ(t.interpolated + t.extrapolated + t.synthesised + t.nudged, 0u);
  EXPECT_EQ(r.lasers.kept, 2u);
  EXPECT_EQ(r.summary().rfind("stamps kept: 6 records; kept 6, interpolated 0", 0), 0u) << r.summary();
}

TEST_F(CarmenStamps, OneBadStampGoesToTheMidpointOfItsFileNeighbours) {
  // The scan's 0 lies between ODOM 10.5 and ODOM 11.5 in the file, whatever its own stamp says.
  CarmenLog log = read({odom(10.0), odom(10.5), flaser(0.0), odom(11.5), odom(12.0)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  ASSERT_TRUE(r.ok);
  EXPECT_FALSE(r.synthesised);
  EXPECT_EQ(log.lasers[0].timestamp, 11.0);
  EXPECT_EQ(r.lasers.invalid, 1u);
  EXPECT_EQ(r.lasers.interpolated, 1u);
  EXPECT_EQ(r.odometry.kept, 4u);
  EXPECT_EQ(log.odometry[1].timestamp, 10.5);
  EXPECT_EQ(log.odometry[2].timestamp, 11.5);
}

TEST_F(CarmenStamps, OutOfOrderAndRepeatedStampsAreInterpolated) {
  CarmenLog log = read({odom(10.0), odom(10.25), odom(50.0), odom(10.75), odom(11.0),  // 50 jumps ahead
                        odom(20.0), odom(20.0), odom(21.0)});                          // 11 -> 20 is fine
  const CarmenStampReport r = repairCarmenStamps(&log);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(log.odometry[2].timestamp, 10.5);
  EXPECT_EQ(log.odometry[6].timestamp, 20.5);  // the repeat spreads towards the next kept stamp
  EXPECT_EQ(log.odometry[5].timestamp, 20.0);
  EXPECT_EQ(r.odometry.out_of_order, 1u);
  EXPECT_EQ(r.odometry.duplicates, 1u);
  EXPECT_EQ(r.odometry.kept, 6u);
  EXPECT_EQ(r.odometry.interpolated, 2u);
}

TEST_F(CarmenStamps, AScanSharingItsStampWithTheRecordBeforeKeepsIt) {
  // Corrected logs write an ODOM with the scan's stamp just before each FLASER.
  CarmenLog log = read({odom(29.0), odom(30.0), flaser(30.0), odom(31.0)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(log.lasers[0].timestamp, 30.0);
  EXPECT_DOUBLE_EQ(log.odometry[1].timestamp, 30.0 - 1e-6);
  EXPECT_EQ(r.odometry.nudged, 1u);
  EXPECT_EQ(r.lasers.nudged, 0u);
  EXPECT_EQ(r.total().kept, 4u);
}

TEST_F(CarmenStamps, AScanOutweighsAFewOdometryRecords) {
  // The scan's 5 contradicts the next two ODOM records: keeping it costs 2 odometry stamps,
  // keeping them costs the scan's.
  const std::vector<std::string> lines{odom(1.0), odom(2.0), flaser(5.0), odom(3.0), odom(4.0), odom(6.0)};
  CarmenLog weighted = read(lines);
  ASSERT_TRUE(repairCarmenStamps(&weighted).ok);
  EXPECT_EQ(weighted.lasers[0].timestamp, 5.0);
  EXPECT_DOUBLE_EQ(weighted.odometry[2].timestamp, 5.0 + 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(weighted.odometry[3].timestamp, 5.0 + 2.0 / 3.0);

  CarmenLog unweighted = read(lines);
  CarmenStampParams p;
  p.laser_weight = 1.0;
  const CarmenStampReport r = repairCarmenStamps(&unweighted, p);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(unweighted.lasers[0].timestamp, 2.5);
  EXPECT_EQ(r.lasers.out_of_order, 1u);
  EXPECT_EQ(unweighted.odometry[2].timestamp, 3.0);
}

TEST_F(CarmenStamps, RecordsBeforeTheFirstAndAfterTheLastKeptStampGoAtTheLogsPeriod) {
  CarmenLog log = read({flaser(0.0), odom(0.0), odom(5.0), odom(5.5), odom(6.0), flaser(-3.0)});
  const CarmenStampReport r = repairCarmenStamps(&log);  // 3 of 6 kept: usable, just
  ASSERT_TRUE(r.ok);
  EXPECT_FALSE(r.synthesised);
  // 0.5 s per record, as between the kept ones.
  EXPECT_EQ(log.lasers[0].timestamp, 4.0);
  EXPECT_EQ(log.odometry[0].timestamp, 4.5);
  EXPECT_EQ(log.lasers[1].timestamp, 6.5);
  EXPECT_EQ(r.total().extrapolated, 3u);
  EXPECT_EQ(r.total().kept, 3u);
}

TEST_F(CarmenStamps, AllGarbageStampsAreSynthesisedOnTheOdometryClock) {
  // infinite-corridor's kinds of garbage: wrapped uint32 printed with 6 digits, negatives, 0.
  CarmenLog log = read({odom(4.29497e+09), odom(-0.446), flaser(0.0), odom(4.29497e+09), odom(0.0),
                        flaser(4.29497e+09), odom(-129.6)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.synthesised);
  EXPECT_EQ(r.clock, "odometry");
  EXPECT_DOUBLE_EQ(r.clock_rate, 6.4);
  EXPECT_EQ(r.total().synthesised, 7u);
  EXPECT_EQ(r.total().kept, 0u);
  EXPECT_EQ(r.total().invalid, 7u);
  // ODOM j at (j + 1) / 6.4 Hz; a scan halfway between the ODOM records around it.
  for (std::size_t j = 0; j < 5; ++j) EXPECT_DOUBLE_EQ(log.odometry[j].timestamp, (j + 1) / 6.4) << j;
  EXPECT_DOUBLE_EQ(log.lasers[0].timestamp, 2.5 / 6.4);
  EXPECT_DOUBLE_EQ(log.lasers[1].timestamp, 4.5 / 6.4);
  EXPECT_NE(r.summary().find("stamps synthesised: 7 records"), std::string::npos) << r.summary();
  EXPECT_NE(r.summary().find("clock: odometry records at 6.4 Hz"), std::string::npos) << r.summary();

  CarmenLog faster = read({odom(0.0), flaser(0.0), odom(0.0), odom(0.0)});
  CarmenStampParams p;
  p.odometry_rate = 10.0;
  ASSERT_TRUE(repairCarmenStamps(&faster, p).ok);
  EXPECT_DOUBLE_EQ(faster.odometry[0].timestamp, 0.1);
  EXPECT_DOUBLE_EQ(faster.lasers[0].timestamp, 0.15);
  EXPECT_DOUBLE_EQ(faster.odometry[2].timestamp, 0.3);
}

TEST_F(CarmenStamps, AFewValidStampsDoNotMakeALogUsable) {
  // 2 valid stamps of 6: below min_kept_fraction 0.5.
  CarmenLog log = read({odom(0.0), odom(3.0), odom(0.0), flaser(0.0), odom(7.0), odom(0.0)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  EXPECT_TRUE(r.synthesised);
  EXPECT_NEAR(r.kept_fraction, 2.0 / 6.0, 1e-12);
  EXPECT_DOUBLE_EQ(log.odometry[1].timestamp, 2.0 / 6.4);  // not 3.0
  EXPECT_DOUBLE_EQ(log.lasers[0].timestamp, 3.5 / 6.4);
}

TEST_F(CarmenStamps, WithoutAnOdometryStreamTheScansAreTheClock) {
  // orebro: one ODOM per scan, every stamp 0.
  CarmenLog log = read({flaser(0.0), odom(0.0), flaser(0.0), odom(0.0), flaser(0.0)});
  const CarmenStampReport r = repairCarmenStamps(&log);
  EXPECT_TRUE(r.synthesised);
  EXPECT_EQ(r.clock, "laser");
  for (std::size_t j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(log.lasers[j].timestamp, (j + 1) / 0.32) << j;
  EXPECT_DOUBLE_EQ(log.odometry[0].timestamp, 1.5 / 0.32);
  EXPECT_DOUBLE_EQ(log.odometry[1].timestamp, 2.5 / 0.32);
}

// Random logs with 10 % of the stamps spoilt in the ways the real logs spoil them: every good
// stamp is kept exactly, every spoilt one lands strictly between its neighbours in the file.
TEST_F(CarmenStamps, InterleavingOrderIsPreservedOnRandomLogs) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double spoilt_values[] = {0.0, -12.5, 4.29497e+09, 1e-3, 1e5};
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::string> lines;
    std::vector<bool> spoilt;
    std::vector<double> truth;
    double t = 100.0;
    for (int i = 0; i < 300; ++i) {
      t += 0.05 + 0.2 * unit(rng);
      const bool bad = i >= 10 && i < 280 && unit(rng) < 0.1;
      const double ts = bad ? spoilt_values[static_cast<std::size_t>(unit(rng) * 5) % 5] : t;
      lines.push_back(unit(rng) < 0.15 ? flaser(ts) : odom(ts));
      if (unit(rng) < 0.1) lines.push_back("NEFF 3");
      spoilt.push_back(bad);
      truth.push_back(t);
    }
    CarmenLog log = read(lines);
    const CarmenStampReport r = repairCarmenStamps(&log);
    ASSERT_TRUE(r.ok);
    ASSERT_FALSE(r.synthesised);
    const std::vector<Stamped> seq = inFileOrder(log);
    ASSERT_EQ(seq.size(), 300u);
    std::size_t spoilt_count = 0;
    for (std::size_t i = 0; i < seq.size(); ++i) {
      if (i > 0) {
        ASSERT_GT(seq[i].stamp, seq[i - 1].stamp) << "trial " << trial << " record " << i;
      }
      if (!spoilt[i]) {
        ASSERT_EQ(seq[i].stamp, truth[i]) << "trial " << trial << " record " << i;
      }
      spoilt_count += spoilt[i] ? 1 : 0;
    }
    EXPECT_EQ(r.total().kept, 300u - spoilt_count);
    EXPECT_EQ(r.total().interpolated + r.total().extrapolated, spoilt_count);
  }
}

TEST(CarmenStampsInCode, ALogWithoutLineNumbers) {
  CarmenLog lasers_only;
  for (double ts : {100.0, std::numeric_limits<double>::quiet_NaN(), 102.0, std::numeric_limits<double>::infinity(),
                    104.0}) {
    core::CarmenLaser l;
    l.timestamp = ts;
    lasers_only.lasers.push_back(l);
  }
  const CarmenStampReport a = repairCarmenStamps(&lasers_only);
  ASSERT_TRUE(a.ok);
  EXPECT_TRUE(a.interleaved);  // one kind: its vector order is the file order
  EXPECT_EQ(lasers_only.lasers[1].timestamp, 101.0);
  EXPECT_EQ(lasers_only.lasers[3].timestamp, 103.0);
  EXPECT_EQ(a.lasers.invalid, 2u);

  // Two kinds and no line numbers: how they interleave is unknown, each kind goes alone.
  CarmenLog two = lasers_only;
  for (double ts : {0.0, 0.0, 0.0}) {
    core::CarmenOdom o;
    o.timestamp = ts;
    two.odometry.push_back(o);
  }
  const CarmenStampReport b = repairCarmenStamps(&two);
  ASSERT_TRUE(b.ok);
  EXPECT_FALSE(b.interleaved);
  EXPECT_EQ(two.lasers[2].timestamp, 102.0);
  EXPECT_EQ(b.lasers.kept, 5u);
  EXPECT_EQ(b.odometry.synthesised, 3u);
  EXPECT_DOUBLE_EQ(two.odometry[2].timestamp, 3.0 / 6.4);
  EXPECT_NE(b.summary().find("no line numbers"), std::string::npos) << b.summary();

  CarmenLog empty;
  const CarmenStampReport c = repairCarmenStamps(&empty);
  EXPECT_TRUE(c.ok);
  EXPECT_EQ(c.total().records, 0u);
}

TEST(CarmenStampsInCode, InvalidParamsLeaveTheLogAlone) {
  CarmenLog log;
  core::CarmenOdom o;
  o.timestamp = -1.0;
  log.odometry.push_back(o);
  CarmenStampParams p;
  EXPECT_EQ(p.validate(), "");
  p.odometry_rate = 0.0;
  EXPECT_NE(p.validate(), "");
  const CarmenStampReport r = repairCarmenStamps(&log, p);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("odometry_rate"), std::string::npos) << r.error;
  EXPECT_EQ(log.odometry[0].timestamp, -1.0);
  EXPECT_EQ(r.summary().rfind("stamps untouched", 0), 0u);
  p = CarmenStampParams();
  p.min_kept_fraction = 1.5;
  EXPECT_NE(p.validate(), "");
  p = CarmenStampParams();
  p.min_step = 0.0;
  EXPECT_NE(p.validate(), "");
  p = CarmenStampParams();
  p.scan_rate = 1e7;  // its period below min_valid_stamp
  EXPECT_NE(p.validate(), "");
  EXPECT_FALSE(repairCarmenStamps(nullptr).ok);
}

// ---------------------------------------------------------------------------------------------

// The 11 shared logs: which are synthesised, and that the others keep (almost) all scan stamps.
TEST(CarmenStampsRealLogs, EveryLog) {
  const std::string dir = topo_em::test::sharedDataDir() + "/carmen";
  const char* const names[] = {"acapulco", "aces",  "belgioioso", "csail",  "edmonton", "fhw",
                               "freiburg-101", "infinite-corridor", "intel", "orebro", "seattle"};
  if (!std::ifstream(dir + "/intel-corrected.log.gz")) GTEST_SKIP() << "no CARMEN logs under " << dir << " (set TOPO_EM_DATA_DIR)";
  const std::set<std::string> unusable{"belgioioso", "csail", "infinite-corridor", "orebro"};
  for (const std::string name : names) {
    SCOPED_TRACE(name);
    CarmenLog log;
    std::string error;
    ASSERT_TRUE(readCarmenLog(dir + "/" + name + "-corrected.log.gz", &log, &error)) << error;
    std::vector<double> raw;
    for (const core::CarmenLaser& l : log.lasers) raw.push_back(l.timestamp);
    const CarmenStampReport r = repairCarmenStamps(&log);
    ASSERT_TRUE(r.ok);
    EXPECT_TRUE(r.interleaved);
    EXPECT_EQ(r.synthesised, unusable.count(name) == 1) << r.summary();
    const CarmenStampCounts t = r.total();
    EXPECT_EQ(t.records, log.lasers.size() + log.odometry.size());
    EXPECT_EQ(t.kept + t.interpolated + t.extrapolated + t.synthesised, t.records);
    const std::vector<Stamped> seq = inFileOrder(log);
    EXPECT_GT(seq.front().stamp, 0.0);
    EXPECT_LT(seq.back().stamp, 4294967295.0);
    // min_step 1 us apart, less the rounding of doubles below 2^32 s (< 0.5 us).
    for (std::size_t i = 1; i < seq.size(); ++i) ASSERT_GT(seq[i].stamp - seq[i - 1].stamp, 0.5e-6) << i;
    if (r.synthesised) {
      // orebro has one ODOM per scan: the scans are its clock.
      EXPECT_EQ(r.clock, name == "orebro" ? "laser" : "odometry");
      continue;
    }
    EXPECT_GE(r.kept_fraction, 0.7);
    std::size_t scans_as_logged = 0;
    for (std::size_t k = 0; k < raw.size(); ++k) scans_as_logged += std::abs(log.lasers[k].timestamp - raw[k]) < 1e-4;
    // intel has 5 scans stamped against file order (0.6-1.9 s); the others none.
    EXPECT_GE(scans_as_logged, raw.size() - (name == "intel" ? 5 : 0)) << r.summary();
  }
}

}  // namespace
}  // namespace io
}  // namespace topo_em

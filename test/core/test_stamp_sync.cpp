// StampSync: readings of several sensors in stamp order whatever their arrival order, late
// data flagged, wall bound, time resets; and through the FeatureExtractor, the observation of
// a scan that does not depend on whether the sonar of just before arrived first.
#include "topo_em/core/stamp_sync.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/core/features.h"

namespace topo_em {
namespace core {
namespace {

constexpr std::size_t kLaser = 0;  // the publishing sensor
constexpr std::size_t kSonar = 1;

FreeAreaReading reading(double area) {
  FreeAreaReading r;
  r.usable = true;
  r.area = area;
  r.range_mean = 1.0;
  return r;
}

StampSync::Params params(double slop = 0.05, double wall_timeout = 0.5) {
  StampSync::Params p;
  p.slop = slop;
  p.wall_timeout = wall_timeout;
  return p;
}

using Key = std::tuple<std::size_t, double, bool>;  // sensor, stamp, late
std::vector<Key> keys(const std::vector<StampSync::Released>& r) {
  std::vector<Key> k;
  for (const auto& x : r) k.emplace_back(x.sensor, x.stamp, x.late);
  return k;
}

TEST(StampSync, ValidateNamesTheParameter) {
  EXPECT_EQ(params().validate(), "");
  EXPECT_EQ(params(0.0, 0.0).validate(), "");  // no wait, no wall bound: both allowed
  EXPECT_NE(params(-0.01).validate().find("sync_slop"), std::string::npos);
  EXPECT_NE(params(std::nan("")).validate().find("sync_slop"), std::string::npos);
  EXPECT_NE(params(0.05, -1.0).validate().find("sync_timeout"), std::string::npos);
  EXPECT_NE(params(0.05, std::numeric_limits<double>::infinity()).validate().find("sync_timeout"),
            std::string::npos);
}

// The case: a scan at t, the sonar of t - 0.01 arriving just after it.
TEST(StampSync, SonarArrivingAfterItsScanIsReleasedFirst) {
  StampSync sync(params(), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, 10.00, 0.000, reading(50.0), &out);
  EXPECT_TRUE(out.empty());  // the sonar has delivered nothing as recent: the scan waits
  sync.add(kSonar, 9.99, 0.001, reading(5.0), &out);
  // The sonar goes on at once (the laser is past it), before the scan, which still waits: the
  // sonar might yet deliver something stamped in (9.99, 10.00].
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 9.99, false}}));
  EXPECT_EQ(sync.pending(), 1u);
  sync.add(kSonar, 10.09, 0.002, reading(5.0), &out);  // now the sonar is past the scan
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 9.99, false}, {kLaser, 10.00, false}}));
  EXPECT_EQ(sync.pending(), 1u);  // 10.09 waits for the laser
}

TEST(StampSync, EqualStampsOthersByIndexPublishingSensorLast) {
  StampSync sync(params(), 3, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, 1.0, 0.0, reading(1.0), &out);
  sync.add(2, 1.0, 0.0, reading(3.0), &out);
  EXPECT_TRUE(out.empty());  // sensor 1 has not delivered 1.0 yet
  sync.add(kSonar, 1.0, 0.0, reading(2.0), &out);
  // Every sensor has delivered 1.0: all due, in (stamp, other sensors by index, publishing
  // sensor last) order: the scan's observation holds the sonars of its stamp.
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 1.0, false}, {2, 1.0, false}, {kLaser, 1.0, false}}));
  EXPECT_EQ(out[0].reading.area, 2.0);
  sync.add(kSonar, 1.0, 0.0, reading(2.5), &out);
  // The duplicate came after the scan went: handed on at once, not late (the extractor counts
  // duplicates).
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(keys(out)[3], Key(kSonar, 1.0, false));
  EXPECT_EQ(out[3].reading.area, 2.5);
  EXPECT_EQ(sync.counters().late[kSonar], 0u);
  // A duplicate while its original waits stays right behind it.
  out.clear();
  sync.add(kLaser, 2.0, 0.0, reading(1.0), &out);
  sync.add(kLaser, 2.0, 0.0, reading(1.5), &out);
  sync.add(2, 2.0, 0.0, reading(3.0), &out);
  EXPECT_TRUE(out.empty());
  sync.add(kSonar, 2.0, 0.0, reading(2.0), &out);
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[2].reading.area, 1.0);
  EXPECT_EQ(out[3].reading.area, 1.5);
}

// A dead sonar holds the laser back by the slop of stamp time, not more.
TEST(StampSync, SilentSensorCostsTheSlopOnly) {
  StampSync sync(params(0.05), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, 1.000, 1.000, reading(1.0), &out);  // wall time = stamp time: a live feed
  sync.add(kLaser, 1.025, 1.025, reading(1.0), &out);
  EXPECT_TRUE(out.empty());
  sync.add(kLaser, 1.050, 1.050, reading(1.0), &out);  // the stamp clock is 0.05 past 1.000
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 1.000, false}}));
  sync.add(kLaser, 1.100, 1.100, reading(1.0), &out);  // 1.025 and 1.050 now too
  EXPECT_EQ(out.size(), 3u);
  EXPECT_EQ(sync.pending(), 1u);
  sync.poll(1.2, &out);  // 1.100: the stamp clock has not moved on; it waits
  EXPECT_EQ(sync.pending(), 1u);
  EXPECT_EQ(sync.counters().released_by_wall_timeout, 0u);
}

// A burst: a stalled process reads ten scans from one connection before the sonar's from the
// other. The stamp clock runs ahead, but the wall clock has not: nothing is released early.
TEST(StampSync, BurstFromOneConnectionIsNotLate) {
  StampSync sync(params(0.05), 2, kLaser);
  std::vector<StampSync::Released> out;
  for (int k = 0; k < 10; ++k) sync.add(kLaser, 1.0 + 0.1 * k, 5.000 + 1e-4 * k, reading(1.0), &out);
  EXPECT_TRUE(out.empty());
  for (int k = 0; k < 10; ++k) sync.add(kSonar, 1.0 + 0.1 * k, 5.002 + 1e-4 * k, reading(2.0), &out);
  ASSERT_EQ(out.size(), 20u);  // each sensor has delivered the other's newest stamp
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_FALSE(out[k].late);
    EXPECT_EQ(out[k].sensor, k % 2 == 0 ? kSonar : kLaser);  // sonar, then the scan of its stamp
  }
  // Once the slop has passed in wall time too, the stamp clock releases alone.
  StampSync wait(params(0.05), 2, kLaser);
  out.clear();
  for (int k = 0; k < 10; ++k) wait.add(kLaser, 1.0 + 0.1 * k, 5.000 + 1e-4 * k, reading(1.0), &out);
  wait.poll(5.051, &out);
  EXPECT_EQ(out.size(), 9u);  // the newest scan is not 0.05 behind the stamp clock
  wait.add(kSonar, 1.05, 5.06, reading(2.0), &out);
  EXPECT_TRUE(out.back().late);
}

TEST(StampSync, ZeroSlopIsArrivalOrder) {
  StampSync sync(params(0.0), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, 1.00, 0.0, reading(1.0), &out);
  sync.add(kSonar, 0.99, 0.0, reading(1.0), &out);
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 1.00, false}, {kSonar, 0.99, true}}));
  EXPECT_EQ(sync.counters().late[kSonar], 1u);
}

TEST(StampSync, LateReadingIsFlaggedCountedAndHandedOn) {
  StampSync sync(params(0.05), 2, kLaser);
  std::vector<StampSync::Released> out;
  for (int k = 0; k <= 4; ++k) sync.add(kLaser, 1.0 + 0.025 * k, 1.0 + 0.025 * k, reading(1.0), &out);
  ASSERT_EQ(out.size(), 3u);  // 1.000, 1.025, 1.050 (the clock is at 1.100)
  out.clear();
  sync.add(kSonar, 1.04, 1.1, reading(2.0), &out);  // 0.06 behind the clock, behind 1.050 released
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 1.04, true}}));
  EXPECT_EQ(sync.counters().late[kSonar], 1u);
  EXPECT_EQ(sync.counters().late[kLaser], 0u);
  out.clear();
  sync.add(kSonar, 1.06, 1.1, reading(2.0), &out);  // within the slop: in order, and 1.075 follows
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 1.06, false}}));
  sync.add(kSonar, 1.20, 1.2, reading(2.0), &out);
  EXPECT_EQ(keys(out), (std::vector<Key>{{kSonar, 1.06, false}, {kLaser, 1.075, false}, {kLaser, 1.100, false}}));
}

TEST(StampSync, WallTimeoutReleasesWhenEverySensorStops) {
  StampSync sync(params(0.05, 0.5), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, 1.00, 100.0, reading(1.0), &out);
  sync.add(kLaser, 1.01, 100.2, reading(1.0), &out);
  sync.poll(100.49, &out);
  EXPECT_TRUE(out.empty());
  sync.poll(100.5, &out);  // 1.00 waited 0.5 s of wall time
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 1.00, false}}));
  sync.poll(100.7, &out);
  EXPECT_EQ(out.size(), 2u);
  EXPECT_EQ(sync.counters().released_by_wall_timeout, 2u);
  // No wall bound (offline): nothing leaves on wall time, flush() empties the buffer.
  StampSync offline(params(0.05, 0.0), 2, kLaser);
  out.clear();
  offline.add(kLaser, 1.00, 0.0, reading(1.0), &out);
  offline.poll(1e9, &out);
  EXPECT_TRUE(out.empty());
  offline.flush(&out);
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 1.00, false}}));
}

TEST(StampSync, TimeGoingBackFlushesTheOldTimeline) {
  StampSync sync(params(0.05), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kSonar, 50.00, 0.0, reading(2.0), &out);
  sync.add(kLaser, 50.01, 0.0, reading(1.0), &out);
  EXPECT_EQ(out.size(), 1u);  // the sonar; the scan waits for the sonar past 50.01
  out.clear();
  sync.add(kSonar, 10.00, 0.0, reading(2.0), &out);  // a bag loop: 40 s back
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 50.01, false}}));  // the old one, not late
  EXPECT_EQ(sync.counters().time_resets, 1u);
  sync.add(kLaser, 10.01, 0.0, reading(1.0), &out);
  sync.add(kSonar, 10.02, 0.0, reading(2.0), &out);
  EXPECT_EQ(keys(out), (std::vector<Key>{{kLaser, 50.01, false}, {kSonar, 10.00, false}, {kLaser, 10.01, false}}));
  EXPECT_EQ(sync.counters().late[kLaser] + sync.counters().late[kSonar], 0u);
}

TEST(StampSync, NonFiniteStampsAndUnknownSensorsPassAtOnce) {
  StampSync sync(params(), 2, kLaser);
  std::vector<StampSync::Released> out;
  sync.add(kLaser, std::nan(""), 0.0, reading(1.0), &out);
  sync.add(7, 1.0, 0.0, reading(1.0), &out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_TRUE(std::isnan(out[0].stamp));
  EXPECT_EQ(out[1].sensor, 7u);
  EXPECT_EQ(sync.pending(), 0u);
}

// The property the nodelet needs: whatever the arrival order, as long as each message arrives
// within the slop (each sensor's own messages in order), the release sequence is the stamp
// order, and so the observations are bit-for-bit those of an in-order feed.
struct Message {
  std::size_t sensor;
  double stamp;
  double arrival;
  double area;
};

std::vector<Message> stream(std::mt19937* rng, double max_delay) {
  std::uniform_real_distribution<double> delay(0.0, max_delay), area(10.0, 60.0);
  std::vector<Message> m;
  double laser_arrival = 0.0, sonar_arrival = 0.0;
  for (int k = 0; k < 400; ++k) {  // 40 Hz laser over 10 s
    const double t = 100.0 + 0.025 * k;
    laser_arrival = std::max(laser_arrival, t + delay(*rng));  // a connection keeps its order
    m.push_back({kLaser, t, laser_arrival, area(*rng)});
    if (k % 3 == 0) {  // ~13 Hz sonar, stamped 0.01 s before the scan, as on the robot
      sonar_arrival = std::max(sonar_arrival, t - 0.01 + delay(*rng));
      m.push_back({kSonar, t - 0.01, sonar_arrival, area(*rng)});
    }
  }
  std::stable_sort(m.begin(), m.end(), [](const Message& a, const Message& b) { return a.arrival < b.arrival; });
  return m;
}

FeatureExtractor::Params extractorParams() {
  FeatureExtractor::Params p;
  p.window = 0.5;
  p.min_count = 2;
  return p;
}

// Observations (values, with NaN where missing) at every released, in-order scan.
std::vector<Eigen::VectorXd> observationsOf(const std::vector<Message>& arrivals, double slop, std::size_t* late) {
  FeatureExtractor ex(extractorParams());
  StampSync sync(params(slop, 0.5), 2, kLaser);
  std::vector<Eigen::VectorXd> obs;
  std::vector<StampSync::Released> out;
  auto consume = [&]() {
    for (const auto& r : out) {
      const auto status = r.sensor == kLaser ? ex.addLaser("laser", r.stamp, r.reading)
                                             : ex.addSonar("sonar", r.stamp, r.reading);
      if (r.sensor == kLaser && !r.late && status == AddStatus::kAdded) obs.push_back(ex.observe(r.stamp).values);
    }
    out.clear();
  };
  for (const Message& m : arrivals) {
    sync.add(m.sensor, m.stamp, m.arrival, reading(m.area), &out);
    consume();
  }
  sync.flush(&out);
  consume();
  *late = sync.counters().late[kLaser] + sync.counters().late[kSonar];
  return obs;
}

bool sameBits(const std::vector<Eigen::VectorXd>& a, const std::vector<Eigen::VectorXd>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    for (Eigen::Index i = 0; i < a[k].size(); ++i) {
      const double x = a[k][i], y = b[k][i];
      if (!(x == y || (std::isnan(x) && std::isnan(y)))) return false;
    }
  }
  return true;
}

TEST(StampSync, ObservationsDoNotDependOnArrivalOrderWithinTheSlop) {
  std::mt19937 rng(11);
  std::vector<Message> in_order = stream(&rng, 0.0);
  std::size_t late = 0;
  const std::vector<Eigen::VectorXd> reference = observationsOf(in_order, 0.05, &late);
  EXPECT_EQ(late, 0u);
  ASSERT_EQ(reference.size(), 400u);
  int present = 0;
  for (const auto& o : reference) present += std::isfinite(o[2]) ? 1 : 0;
  EXPECT_GT(present, 390);  // the sonar features are there (the first windows fill up)
  for (unsigned seed = 1; seed <= 5; ++seed) {
    std::mt19937 r(seed);
    // Up to 40 ms of delay per message: scans overtake the sonar of 10 ms before them often.
    std::vector<Message> shuffled = stream(&r, 0.04);
    // Same stamps and areas as in_order, other arrival order.
    std::vector<Message> same = in_order;
    for (Message& m : same) {
      const auto it = std::find_if(shuffled.begin(), shuffled.end(), [&](const Message& s) {
        return s.sensor == m.sensor && s.stamp == m.stamp;
      });
      m.arrival = it->arrival;
    }
    std::stable_sort(same.begin(), same.end(),
                     [](const Message& a, const Message& b) { return a.arrival < b.arrival; });
    int overtaken = 0;  // sonar readings that arrive after the scan 10 ms after them
    for (std::size_t k = 0; k < same.size(); ++k) {
      if (same[k].sensor != kSonar) continue;
      for (std::size_t j = 0; j < k; ++j)
        overtaken += (same[j].sensor == kLaser && same[j].stamp > same[k].stamp) ? 1 : 0;
    }
    EXPECT_GT(overtaken, 20) << "seed " << seed << ": the arrival order must differ from the stamp order";
    EXPECT_TRUE(sameBits(observationsOf(same, 0.05, &late), reference)) << "seed " << seed;
    EXPECT_EQ(late, 0u) << "seed " << seed;
    // Without the wait (slop 0: the previous nodelet) the same arrivals give other observations.
    EXPECT_FALSE(sameBits(observationsOf(same, 0.0, &late), reference)) << "seed " << seed;
    EXPECT_GT(late, 0u);
  }
}

}  // namespace
}  // namespace core
}  // namespace topo_em

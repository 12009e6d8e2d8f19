// The mapper as one object: dynamic EM + transitions (core/online_mapper.h).
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/core/online_mapper.h"

namespace topo_em {
namespace core {
namespace {

OnlineMapperParams params2d() {
  OnlineMapperParams p;
  p.dynamic_em.feature_lower = Eigen::Vector2d(0.0, 0.0);
  p.dynamic_em.feature_upper = Eigen::Vector2d(100.0, 100.0);
  return p;
}

// Places visited in order, 150 observations each, 0.1 s apart: corridor (10, 10),
// entrance (50, 50), room (90, 10); corridor -> entrance -> room -> entrance -> corridor.
void feedTour(OnlineMapper* mapper, std::mt19937_64* rng, double t0 = 0.0) {
  const Eigen::Vector2d centre[3] = {{10, 10}, {50, 50}, {90, 10}};
  std::normal_distribution<double> noise(0.0, 2.0);
  double t = t0;
  for (int place : {0, 1, 2, 1, 0})
    for (int k = 0; k < 150; ++k, t += 0.1)
      mapper->addObservation(centre[place] + Eigen::Vector2d(noise(*rng), noise(*rng)), t);
}

int stateNear(const TopoMap& map, double x, double y) {
  for (int j = 0; j < map.numStates(); ++j)
    if ((map.states[j].mean - Eigen::Vector2d(x, y)).norm() < 3.0) return j;
  return -1;
}

RefitScheduleParams periods(int period_observations, double period_seconds, double growth = 0.0,
                            double max_interval = 0.0) {
  RefitScheduleParams p;
  p.period_observations = period_observations;
  p.period_seconds = period_seconds;
  p.growth = growth;
  p.max_interval = max_interval;
  return p;
}

// The indices (from 0) of the observations at which a re-fit runs, each observation stored
// (the store after observation k holds min(k + 1, capacity)); *skipped counts the due ones left out.
std::vector<int> runAt(const std::vector<double>& stamps, const RefitScheduleParams& params,
                       std::size_t capacity = 1000000, std::size_t* skipped = nullptr) {
  RefitSchedule schedule;
  std::vector<int> run;
  for (std::size_t k = 0; k < stamps.size(); ++k)
    if (schedule.observe(stamps[k], std::min(k + 1, capacity), params) == RefitSchedule::Decision::kRefit)
      run.push_back(static_cast<int>(k));
  if (skipped) *skipped = schedule.skipped();
  return run;
}

// Without the growth rule (growth 0) every due re-fit runs: the periods alone.
std::vector<int> dueAt(const std::vector<double>& stamps, int period_observations, double period_seconds) {
  std::size_t skipped = 1;
  const std::vector<int> due = runAt(stamps, periods(period_observations, period_seconds), 1000000, &skipped);
  EXPECT_EQ(skipped, 0u);
  return due;
}

std::vector<double> stampsEvery(double dt, int n, double t0 = 0.0) {
  std::vector<double> stamps;
  for (int k = 0; k < n; ++k) stamps.push_back(t0 + dt * k);
  return stamps;
}

TEST(RefitSchedule, EveryNObservations) {
  const std::vector<double> stamps(10, 0.0);  // the stamps do not matter with the clocks off
  EXPECT_EQ(dueAt(stamps, 3, 0.0), (std::vector<int>{2, 5, 8}));
  EXPECT_EQ(dueAt(stamps, 1, 0.0), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(RefitSchedule, EverySecondsOfStampTimeAndTheCountRestartsWithIt) {
  // 1 s of stamp time from the first observation (0.0): due at 1.0, then >= 1 s later at 2.1.
  const std::vector<double> stamps = {0.0, 0.4, 0.8, 1.0, 1.5, 1.9, 2.1, 2.2};
  EXPECT_EQ(dueAt(stamps, 100, 1.0), (std::vector<int>{3, 6}));
  // 3 observations or 0.5 s: the count fires at index 2 (0.8, restarting the clock), the clock
  // at index 4 (1.5) and index 6 (2.1); had the clock's re-fit not restarted the count, index 5
  // would be the third observation since index 2.
  EXPECT_EQ(dueAt(stamps, 3, 0.5), (std::vector<int>{2, 4, 6}));
}

TEST(RefitSchedule, NegativeStampsKeepTheClock) {
  // Any finite stamp is a time: from -10.0, 1 s of stamp time is due at -9.0 and at -8.0, as
  // from 0 (a negative stamp was taken for "no stamp yet" and restarted the clock each time).
  EXPECT_EQ(dueAt(stampsEvery(0.25, 10, -10.0), 100, 1.0), dueAt(stampsEvery(0.25, 10, 0.0), 100, 1.0));
  EXPECT_EQ(dueAt(stampsEvery(0.25, 10, -10.0), 100, 1.0), (std::vector<int>{4, 8}));
  // max_interval too: growth 100 never lets the store's growth run a re-fit, 2 s of stamps do.
  EXPECT_EQ(runAt(stampsEvery(0.25, 20, -10.0), periods(1, 0.0, 100.0, 2.0)), (std::vector<int>{0, 8, 16}));
}

TEST(RefitSchedule, StampGoingBackRestartsTheClock) {
  // A bag loop: 10.0 -> 5.0 restarts the clock at 5.0, so 5.9 is not due, 6.0 is.
  EXPECT_EQ(dueAt({10.0, 10.5, 5.0, 5.9, 6.0}, 100, 1.0), (std::vector<int>{4}));
}

TEST(RefitSchedule, PeriodsMayChangeBetweenObservations) {
  RefitSchedule s;
  using D = RefitSchedule::Decision;
  EXPECT_EQ(s.observe(0.0, 1, periods(5, 0.0)), D::kNotDue);
  EXPECT_EQ(s.observe(0.1, 2, periods(5, 0.0)), D::kNotDue);
  EXPECT_EQ(s.observe(0.2, 3, periods(2, 0.0)), D::kRefit);  // lowered to 2 (dynamic_reconfigure): 3 seen, due now
  EXPECT_EQ(s.observe(0.3, 4, periods(2, 0.0)), D::kNotDue);
  EXPECT_EQ(s.observe(0.4, 5, periods(2, 0.0)), D::kRefit);
  // Growth raised to 1 (store 5 at the last re-fit): the next due one (2 since) is left out, then
  // lowered back to 0: the one after runs.
  EXPECT_EQ(s.observe(0.5, 6, periods(2, 0.0, 1.0)), D::kNotDue);
  EXPECT_EQ(s.observe(0.6, 7, periods(2, 0.0, 1.0)), D::kSkipped);
  EXPECT_EQ(s.observe(0.7, 8, periods(2, 0.0, 0.0)), D::kNotDue);
  EXPECT_EQ(s.observe(0.8, 9, periods(2, 0.0, 0.0)), D::kRefit);
  EXPECT_EQ(s.skipped(), 1u);
}

// Due every 10 observations; a due re-fit runs when the observations since the last one that ran
// are >= 0.5 x the store at it. By hand (observation counts): 10 (the first), 20 (10 >= 5), 30
// (10 >= 10), 40 left out (10 < 15), 50 (20 >= 15), 60 and 70 left out (10, 20 < 25), 80 (30),
// 90-110 left out (< 40), 120 (40 >= 40), 130 left out: 6 run, 7 left out.
TEST(RefitSchedule, GrowthRuleRunsAsTheStoreGrows) {
  std::size_t skipped = 0;
  EXPECT_EQ(runAt(stampsEvery(0.1, 130), periods(10, 0.0, 0.5), 1000000, &skipped),
            (std::vector<int>{9, 19, 29, 49, 79, 119}));
  EXPECT_EQ(skipped, 7u);
}

// The same with a store of at most 40 observations: from the re-fit at 50 (store 40) on, every
// 0.5 x 40 = 20 observations: 10, 20, 30, 50, 70, 90, 110, 130.
TEST(RefitSchedule, GrowthRuleIsBoundedByTheStoreCapacity) {
  std::size_t skipped = 0;
  EXPECT_EQ(runAt(stampsEvery(0.1, 130), periods(10, 0.0, 0.5), 40, &skipped),
            (std::vector<int>{9, 19, 29, 49, 69, 89, 109, 129}));
  EXPECT_EQ(skipped, 5u);  // 40, 60, 80, 100, 120
}

// Growth 1 (the store must double), due every 10 observations, 4 Hz (observation k at 0.25 k s).
// Growth alone: 10, 20 (10 >= 10), 40 (20 >= 20), 80 (40 >= 40). With a 5 s bound: 10 (2.25 s),
// 20 (4.75 s), 40 (9.75 s), then 50 (12.25 s) is 2.5 s after 40 and left out, 60 (14.75 s) is
// 5.0 s after: runs by the bound; 70 left out, 80 (19.75 s) runs, 90 left out, 100 runs.
TEST(RefitSchedule, MaxIntervalBoundsTheTimeBetweenRefits) {
  const std::vector<double> stamps = stampsEvery(0.25, 100);
  EXPECT_EQ(runAt(stamps, periods(10, 0.0, 1.0, 0.0)), (std::vector<int>{9, 19, 39, 79}));
  std::size_t skipped = 0;
  EXPECT_EQ(runAt(stamps, periods(10, 0.0, 1.0, 5.0), 1000000, &skipped), (std::vector<int>{9, 19, 39, 59, 79, 99}));
  EXPECT_EQ(skipped, 4u);  // 30, 50, 70, 90
}

// A bag loop restarts the bound's clock: 20 observations at 100.00..104.75 s, then the stamps
// start again at 0 s. Growth 100 never lets one through after the first (at 102.25 s), so only
// the 5 s bound does: 20 (104.75) is 2.5 s after it; after the loop the clock restarts at 0.0,
// so 30 (2.25 s) and 40 (4.75 s) are left out and 50 (7.25 s) runs, then 70 (12.25 s). Without
// the restart no later stamp would ever be 5 s after 102.25.
TEST(RefitSchedule, StampGoingBackRestartsTheMaxIntervalClock) {
  std::vector<double> stamps = stampsEvery(0.25, 20, 100.0);
  const std::vector<double> looped = stampsEvery(0.25, 50, 0.0);
  stamps.insert(stamps.end(), looped.begin(), looped.end());
  EXPECT_EQ(runAt(stamps, periods(10, 0.0, 100.0, 5.0)), (std::vector<int>{9, 49, 69}));
}

// All-missing observations are not stored: the growth rule counts the observations (the
// schedule's own count), against the store the mapper reports at the last re-fit.
TEST(RefitSchedule, GrowthIsMeasuredAgainstTheStoreTheMapperReports) {
  RefitSchedule s;
  using D = RefitSchedule::Decision;
  const RefitScheduleParams p = periods(2, 0.0, 1.0);
  EXPECT_EQ(s.observe(0.0, 0, p), D::kNotDue);
  EXPECT_EQ(s.observe(0.1, 0, p), D::kRefit);     // the first due one runs, store 0
  EXPECT_EQ(s.observe(0.2, 1, p), D::kNotDue);
  EXPECT_EQ(s.observe(0.3, 2, p), D::kRefit);     // 2 since >= 1 x 0
  EXPECT_EQ(s.observe(0.4, 3, p), D::kNotDue);
  EXPECT_EQ(s.observe(0.5, 4, p), D::kRefit);     // 2 since >= 1 x 2
  EXPECT_EQ(s.observe(0.6, 5, p), D::kNotDue);
  EXPECT_EQ(s.observe(0.7, 6, p), D::kSkipped);   // 2 since < 1 x 4
}

TEST(RefitSchedule, ParametersAreValidated) {
  EXPECT_EQ(RefitScheduleParams().validate(), "");
  EXPECT_DOUBLE_EQ(RefitScheduleParams().growth, 0.25);
  EXPECT_DOUBLE_EQ(RefitScheduleParams().max_interval, 60.0);
  EXPECT_EQ(periods(0, 0.0).validate(), "refit_period_observations must be >= 1");
  EXPECT_EQ(periods(1, -1.0).validate(), "refit_period must be finite and >= 0");
  EXPECT_EQ(periods(1, 0.0, -0.1).validate(), "refit_growth must be finite and >= 0");
  EXPECT_EQ(periods(1, 0.0, std::nan("")).validate(), "refit_growth must be finite and >= 0");
  EXPECT_EQ(periods(1, 0.0, 0.0, -1.0).validate(), "refit_max_interval must be finite and >= 0");
  EXPECT_EQ(periods(1, 0.0, 0.0, HUGE_VAL).validate(), "refit_max_interval must be finite and >= 0");
}

TEST(OnlineMapper, SegmentBreaksAtGapsAndTimeJumpsBack) {
  Eigen::VectorXd stamps(7);
  stamps << 0, 1, 2, 10, 11, 5, 6;
  EXPECT_EQ(OnlineMapper::segmentBreaks(stamps, 5.0), (std::vector<std::size_t>{3, 5}));
  EXPECT_TRUE(OnlineMapper::segmentBreaks(Eigen::VectorXd::LinSpaced(5, 0, 4), 1.0).empty());
}

TEST(OnlineMapper, ChainOfPlacesGivesChainOfTransitions) {
  OnlineMapper mapper(params2d(), {"a", "b"}, {"m^2", "m^2"});
  std::mt19937_64 rng(3);
  feedTour(&mapper, &rng);
  const FitResult fit = mapper.refit();
  ASSERT_TRUE(fit.fitted) << fit.message;
  const TopoMap& map = mapper.map();
  ASSERT_EQ(map.numStates(), 3);
  EXPECT_EQ(map.validate(), "");
  const int c = stateNear(map, 10, 10), e = stateNear(map, 50, 50), r = stateNear(map, 90, 10);
  ASSERT_GE(c, 0);
  ASSERT_GE(e, 0);
  ASSERT_GE(r, 0);
  // 4 place changes among 749 consecutive pairs: corridor->entrance once in 299 corridor pairs, etc.
  EXPECT_NEAR(map.transitions(c, e), 1.0 / 299.0, 2e-3);
  EXPECT_NEAR(map.transitions(e, r), 1.0 / 299.0, 2e-3);
  // The room is reached from the corridor only through the entrance.
  EXPECT_LT(map.transitions(c, r), 1e-4);
  EXPECT_LT(map.transitions(r, c), 1e-4);
  EXPECT_GT(map.transitions(r, r), 0.99);
}

TEST(OnlineMapper, GapsAreNotTransitions) {
  OnlineMapper mapper(params2d(), {"a", "b"}, {"", ""});
  std::mt19937_64 rng(4);
  // Corridor, then (bag loop: time back to 0) room: the jump must not count as corridor -> room.
  std::normal_distribution<double> noise(0.0, 2.0);
  for (int k = 0; k < 200; ++k) mapper.addObservation(Eigen::Vector2d(10 + noise(rng), 10 + noise(rng)), 100 + 0.1 * k);
  for (int k = 0; k < 200; ++k) mapper.addObservation(Eigen::Vector2d(90 + noise(rng), 10 + noise(rng)), 0.1 * k);
  ASSERT_TRUE(mapper.refit().fitted);
  const TopoMap& map = mapper.map();
  ASSERT_EQ(map.numStates(), 2);
  EXPECT_EQ(mapper.lastBreaks(), 1u);
  EXPECT_LT(map.transitions(stateNear(map, 10, 10), stateNear(map, 90, 10)), 1e-3);
}

TEST(OnlineMapper, LoadedMapKeepsItsIdsAndWarmStartsTheNextFit) {
  OnlineMapper first(params2d(), {"a", "b"}, {"", ""});
  std::mt19937_64 rng(5);
  feedTour(&first, &rng);
  ASSERT_TRUE(first.refit().fitted);
  const TopoMap saved = first.map();

  OnlineMapper second(params2d(), {"a", "b"}, {"", ""});
  ASSERT_EQ(second.setMap(saved), "");
  EXPECT_EQ(second.map().states.size(), saved.states.size());
  feedTour(&second, &rng, 1000.0);
  ASSERT_TRUE(second.refit().fitted);
  ASSERT_EQ(second.map().numStates(), 3);
  for (const MapState& s : saved.states) EXPECT_GE(second.map().indexOf(s.id), 0) << "id " << s.id << " lost";

  OnlineMapper other(params2d(), {"a", "c"}, {"", ""});
  EXPECT_NE(other.setMap(saved), "");  // another feature set
  TopoMap broken = saved;
  broken.states[0].weight = 2.0;
  EXPECT_NE(second.setMap(broken), "");
  EXPECT_EQ(second.map().numStates(), 3);  // the running map is kept
}

TEST(OnlineMapper, ThresholdsChangeAtRunTimeButNotTheBounds) {
  OnlineMapper mapper(params2d(), {"a", "b"}, {"", ""});
  std::mt19937_64 rng(6);
  feedTour(&mapper, &rng);
  OnlineMapperParams p = params2d();
  p.dynamic_em.entropy_threshold = 4.0;
  p.dynamic_em.em.delta_threshold = 1e-4;
  EXPECT_EQ(mapper.setParams(p), "");
  EXPECT_EQ(mapper.params().dynamic_em.entropy_threshold, 4.0);
  EXPECT_EQ(mapper.dynamicEm().params().em.delta_threshold, 1e-4);
  EXPECT_EQ(mapper.dynamicEm().storeSize(), 750u);  // the store survives
  p.dynamic_em.feature_upper = Eigen::Vector2d(200.0, 200.0);
  EXPECT_NE(mapper.setParams(p), "");
  p = params2d();
  p.max_gap = -1.0;
  EXPECT_NE(mapper.setParams(p), "");
  EXPECT_TRUE(mapper.refit().fitted);
}

// ~sample_size and ~covariance_type at run time (the mapper nodelet's dynamic_reconfigure):
// the map keeps its structure until the next re-fit, which searches with the new rule and
// model. AR(1) noise (phi 0.9) within each place makes tau > 1 under the effective rule.
TEST(OnlineMapper, SampleSizeAndCovarianceTypeChangeAtRunTime) {
  OnlineMapper mapper(params2d(), {"a", "b"}, {"", ""});
  std::mt19937_64 rng(8);
  std::normal_distribution<double> unit(0.0, 1.0);
  const Eigen::Vector2d centre[2] = {{20, 20}, {70, 60}};
  Eigen::Vector2d noise = Eigen::Vector2d::Zero();
  double t = 0.0;
  auto feed = [&](int place, int n) {
    for (int k = 0; k < n; ++k, t += 0.1) {
      noise = 0.9 * noise + std::sqrt(1.0 - 0.81) * 3.0 * Eigen::Vector2d(unit(rng), unit(rng));
      mapper.addObservation(centre[place] + noise, t);
    }
  };
  feed(0, 300);
  feed(1, 300);
  ASSERT_TRUE(mapper.refit().fitted);
  EXPECT_EQ(mapper.map().covariance_type, "full");
  EXPECT_GT(mapper.map().report.autocorrelation_time, 1.5);
  bool off_diagonal = false;
  for (const MapState& s : mapper.map().states) off_diagonal = off_diagonal || s.covariance(0, 1) != 0.0;
  EXPECT_TRUE(off_diagonal);

  OnlineMapperParams p = mapper.params();
  p.dynamic_em.sample_size = SampleSize::Independent;
  p.dynamic_em.em.covariance_type = CovarianceType::Diagonal;
  ASSERT_EQ(mapper.setParams(p), "");
  EXPECT_EQ(mapper.map().covariance_type, "full");  // the states are still the full ones
  feed(1, 50);
  const FitResult fit = mapper.refit();
  ASSERT_TRUE(fit.fitted);
  EXPECT_TRUE(fit.searched);  // new parameters: the add/remove search runs at once
  EXPECT_EQ(mapper.map().covariance_type, "diagonal");
  for (const MapState& s : mapper.map().states) {
    EXPECT_EQ(s.covariance(0, 1), 0.0) << "state " << s.id;
    EXPECT_EQ(s.covariance(1, 0), 0.0) << "state " << s.id;
  }
  EXPECT_EQ(mapper.map().report.autocorrelation_time, 1.0);
  EXPECT_DOUBLE_EQ(mapper.map().report.effective_observations, 650.0);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

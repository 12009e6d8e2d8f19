// The mapper as one object: dynamic EM + transitions (core/online_mapper.h).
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

// The indices (from 0) of the observations at which a re-fit is due.
std::vector<int> dueAt(const std::vector<double>& stamps, int period_observations, double period_seconds) {
  RefitSchedule schedule;
  std::vector<int> due;
  for (std::size_t k = 0; k < stamps.size(); ++k)
    if (schedule.observe(stamps[k], period_observations, period_seconds)) due.push_back(static_cast<int>(k));
  return due;
}

TEST(RefitSchedule, EveryNObservations) {
  const std::vector<double> stamps(10, 0.0);  // the stamps do not matter with the clock off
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

TEST(RefitSchedule, StampGoingBackRestartsTheClock) {
  // A bag loop: 10.0 -> 5.0 restarts the clock at 5.0, so 5.9 is not due, 6.0 is.
  EXPECT_EQ(dueAt({10.0, 10.5, 5.0, 5.9, 6.0}, 100, 1.0), (std::vector<int>{4}));
}

TEST(RefitSchedule, PeriodsMayChangeBetweenObservations) {
  RefitSchedule s;
  EXPECT_FALSE(s.observe(0.0, 5, 0.0));
  EXPECT_FALSE(s.observe(0.1, 5, 0.0));
  EXPECT_TRUE(s.observe(0.2, 2, 0.0));  // lowered to 2 (dynamic_reconfigure): 3 seen, due now
  EXPECT_FALSE(s.observe(0.3, 2, 0.0));
  EXPECT_TRUE(s.observe(0.4, 2, 0.0));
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

#include "topo_em/core/hmm.h"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace topo_em {
namespace core {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
const double kLogSqrt2Pi = 0.5 * std::log(2.0 * M_PI);

MapState makeState(std::uint32_t id, double weight, const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov) {
  MapState s;
  s.id = id;
  s.weight = weight;
  s.mean = mean;
  s.covariance = cov;
  return s;
}

// Two 1-D states: id 7 ~ N(0, 1), id 9 ~ N(2, 1), equal weights.
TopoMap twoStateMap() {
  TopoMap map;
  map.feature_names = {"x"};
  map.states.push_back(makeState(7, 0.5, Eigen::VectorXd::Constant(1, 0.0), Eigen::MatrixXd::Identity(1, 1)));
  map.states.push_back(makeState(9, 0.5, Eigen::VectorXd::Constant(1, 2.0), Eigen::MatrixXd::Identity(1, 1)));
  map.transitions.resize(2, 2);
  map.transitions << 0.9, 0.1, 0.2, 0.8;
  return map;
}

// The model exactly as the map states it: no floor on transitions or emissions.
HmmParams exactParams() {
  HmmParams p;
  p.transition_floor = 0.0;
  p.max_log_emission_ratio = kInf;
  return p;
}

Eigen::VectorXd scalar(double v) { return Eigen::VectorXd::Constant(1, v); }

void expectProbabilityVector(const Eigen::VectorXd& b) {
  ASSERT_GT(b.size(), 0);
  EXPECT_TRUE(b.allFinite());
  EXPECT_TRUE((b.array() >= 0.0).all());
  EXPECT_NEAR(b.sum(), 1.0, 1e-12);
}

// Random SPD covariance: L L^T + 0.2 I, made exactly symmetric.
Eigen::MatrixXd randomCovariance(int m, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Eigen::MatrixXd l(m, m);
  for (int r = 0; r < m; ++r)
    for (int c = 0; c < m; ++c) l(r, c) = 0.6 * n01(*rng);
  Eigen::MatrixXd cov = l * l.transpose() + 0.2 * Eigen::MatrixXd::Identity(m, m);
  return 0.5 * (cov + cov.transpose());
}

TopoMap randomMap(int n, int m, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  TopoMap map;
  for (int k = 0; k < m; ++k) map.feature_names.push_back("f" + std::to_string(k));
  Eigen::VectorXd w(n);
  for (int j = 0; j < n; ++j) w[j] = u(*rng);
  w /= w.sum();
  for (int j = 0; j < n; ++j) {
    Eigen::VectorXd mean(m);
    for (int k = 0; k < m; ++k) mean[k] = 1.5 * n01(*rng);
    map.states.push_back(makeState(static_cast<std::uint32_t>(100 + j), w[j], mean, randomCovariance(m, rng)));
  }
  map.transitions.resize(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) map.transitions(i, j) = u(*rng);
    map.transitions.row(i) /= map.transitions.row(i).sum();
  }
  return map;
}

// Observations drawn near the states, with ~20% of the entries missing.
Eigen::MatrixXd randomObservations(const TopoMap& map, int t_rows, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, map.numStates() - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixXd obs(t_rows, map.numFeatures());
  for (int t = 0; t < t_rows; ++t) {
    const MapState& s = map.states[static_cast<std::size_t>(pick(*rng))];
    for (int k = 0; k < map.numFeatures(); ++k) obs(t, k) = u(*rng) < 0.2 ? kNaN : s.mean[k] + n01(*rng);
  }
  return obs;
}

// log p(path, O) straight from the map's numbers (no HmmModel), for brute force.
double pathLogProbability(const TopoMap& map, const Eigen::MatrixXd& obs, const std::vector<int>& path) {
  std::vector<Gaussian> g;
  for (const MapState& s : map.states) g.emplace_back(s.mean, s.covariance);
  double lp = std::log(map.states[static_cast<std::size_t>(path[0])].weight);
  for (std::size_t t = 0; t < path.size(); ++t) {
    if (t > 0) lp += std::log(map.transitions(path[t - 1], path[t]));
    lp += g[static_cast<std::size_t>(path[t])].logPdf(obs.row(static_cast<Eigen::Index>(t)).transpose());
  }
  return lp;
}

// Calls f(path) for every one of n^T paths.
template <typename F>
void forEachPath(int n, int t_rows, F f) {
  std::vector<int> path(static_cast<std::size_t>(t_rows), 0);
  while (true) {
    f(path);
    int t = 0;
    while (t < t_rows && ++path[static_cast<std::size_t>(t)] == n) path[static_cast<std::size_t>(t++)] = 0;
    if (t == t_rows) return;
  }
}

TEST(HmmParams, ValidateNamesEachBadField) {
  EXPECT_EQ(HmmParams().validate(), "");
  HmmParams p;
  p.default_self_transition = 1.5;
  EXPECT_NE(p.validate().find("default_self_transition"), std::string::npos);
  p = HmmParams();
  p.transition_floor = 1.0;
  EXPECT_NE(p.validate().find("transition_floor"), std::string::npos);
  p = HmmParams();
  p.new_state_prior = kNaN;
  EXPECT_NE(p.validate().find("new_state_prior"), std::string::npos);
  p = HmmParams();
  p.max_log_emission_ratio = 0.0;
  EXPECT_NE(p.validate().find("max_log_emission_ratio"), std::string::npos);
  p.max_log_emission_ratio = kInf;  // disables the floor: allowed
  EXPECT_EQ(p.validate(), "");
  p.transition_floor = -0.1;
  EXPECT_THROW(HmmFilter{p}, std::invalid_argument);
}

// Hand computation (phi = standard normal density, phi(0) = 0.398942, phi(2) = phi(0) e^-2):
//  t1, o = 0 (no prediction: the belief is pi = [0.5, 0.5]):
//     alpha ∝ [0.5 phi(0), 0.5 phi(2)] -> P(id 7) = 1 / (1 + e^-2) = 0.880797
//     log p(o1) = log(0.5 phi(0) (1 + e^-2)) = -1.485158
//  t2, o = 1: predicted P(7) = 0.9 * 0.880797 + 0.2 * 0.119203 = 0.816558; both emissions are
//     phi(1), so the belief is the prediction; log p(o2 | o1) = log phi(1) = -1.418939
//  t3, o = NaN: prediction only, P(7) = 0.9 * 0.816558 + 0.2 * 0.183442 = 0.771591
//  t4, o = 2: predicted P(7) = 0.9 * 0.771591 + 0.2 * 0.228409 = 0.740113;
//     P(7) = 0.740113 e^-2 / (0.740113 e^-2 + 0.259887) = 0.278193;
//     log p(o4 | o1..3) = log(phi(0) (0.740113 e^-2 + 0.259887)) = -1.940451
TEST(HmmFilter, MatchesHandComputedForwardRecursion) {
  HmmFilter filter(exactParams());
  ASSERT_EQ(filter.setMap(twoStateMap()), "");
  EXPECT_NEAR(filter.belief()[0], 0.5, 1e-15);

  HmmUpdate u = filter.update(scalar(0.0));
  EXPECT_EQ(u.status, HmmUpdateStatus::kUpdated);
  EXPECT_NEAR(u.belief[0], 0.8807970779778824, 1e-12);
  EXPECT_NEAR(u.log_predictive, -1.4851577027216454, 1e-12);
  EXPECT_EQ(u.best_index, 0);
  EXPECT_EQ(u.best_id, 7u);
  EXPECT_NEAR(u.best_probability, 0.8807970779778824, 1e-12);
  EXPECT_EQ(u.observed_features, 1);

  u = filter.update(scalar(1.0));
  EXPECT_NEAR(u.belief[0], 0.8165579545845177, 1e-12);
  EXPECT_NEAR(u.log_predictive, -kLogSqrt2Pi - 0.5, 1e-12);

  u = filter.update(scalar(kNaN));
  EXPECT_EQ(u.status, HmmUpdateStatus::kPredictionOnly);
  EXPECT_EQ(u.observed_features, 0);
  EXPECT_NEAR(u.belief[0], 0.7715905682091624, 1e-12);
  EXPECT_EQ(u.log_predictive, 0.0);

  u = filter.update(scalar(2.0));
  EXPECT_NEAR(u.belief[0], 0.27819313989416633, 1e-12);
  EXPECT_NEAR(u.belief[1], 1.0 - 0.27819313989416633, 1e-12);
  EXPECT_NEAR(u.log_predictive, -1.9404507388345134, 1e-12);
  EXPECT_EQ(u.best_index, 1);
  EXPECT_EQ(u.best_id, 9u);
  expectProbabilityVector(u.belief);

  EXPECT_EQ(filter.steps(), 4u);
  EXPECT_NEAR(filter.logLikelihood(), -1.4851577027216454 - kLogSqrt2Pi - 0.5 - 1.9404507388345134, 1e-11);

  filter.reset();
  EXPECT_NEAR(filter.belief()[0], 0.5, 1e-15);
  EXPECT_EQ(filter.steps(), 0u);
  EXPECT_EQ(filter.logLikelihood(), 0.0);
  u = filter.update(scalar(0.0));  // after reset the first step again has no prediction
  EXPECT_NEAR(u.belief[0], 0.8807970779778824, 1e-12);
}

TEST(HmmFilter, PartiallyMissingObservationUsesTheMarginal) {
  // Two 2-D states that differ only in feature 1; feature 0 missing leaves the 1-D marginals.
  TopoMap map;
  map.feature_names = {"a", "b"};
  Eigen::MatrixXd cov(2, 2);
  cov << 4.0, 1.0, 1.0, 1.0;
  Eigen::VectorXd m0(2), m1(2);
  m0 << 5.0, 0.0;
  m1 << 5.0, 2.0;
  map.states.push_back(makeState(1, 0.5, m0, cov));
  map.states.push_back(makeState(2, 0.5, m1, cov));
  HmmFilter filter(exactParams());
  ASSERT_EQ(filter.setMap(map), "");
  Eigen::VectorXd o(2);
  o << kNaN, 0.0;
  const HmmUpdate u = filter.update(o);
  EXPECT_EQ(u.observed_features, 1);
  // marginal of feature b is N(mean_b, 1): same numbers as t1 of the hand example
  EXPECT_NEAR(u.belief[0], 0.8807970779778824, 1e-12);
  EXPECT_NEAR(u.log_predictive, -1.4851577027216454, 1e-12);
}

TEST(HmmModel, DefaultStickyTransitionsAndFloor) {
  TopoMap map = twoStateMap();
  map.states.push_back(makeState(11, 0.0, Eigen::VectorXd::Constant(1, 4.0), Eigen::MatrixXd::Identity(1, 1)));
  map.transitions.resize(0, 0);
  HmmParams p;
  p.default_self_transition = 0.9;
  p.transition_floor = 0.03;
  HmmModel model;
  ASSERT_EQ(HmmModel::build(map, p, &model), "");
  // A = 0.9 on the diagonal, 0.05 elsewhere; A' = 0.97 A + 0.01
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(model.transitions(i, j), i == j ? 0.883 : 0.0585, 1e-15);
  }
  // pi' = 0.97 [0.5, 0.5, 0] + 0.01: the weight-0 state stays reachable
  EXPECT_NEAR(model.initial[0], 0.495, 1e-15);
  EXPECT_NEAR(model.initial[2], 0.01, 1e-15);
  p.initial_belief_from_weights = false;
  ASSERT_EQ(HmmModel::build(map, p, &model), "");
  EXPECT_NEAR(model.initial[2], 1.0 / 3.0, 1e-15);

  HmmModel untouched = model;
  map.states[0].covariance(0, 0) = -1.0;
  EXPECT_NE(HmmModel::build(map, p, &model).find("invalid map"), std::string::npos);
  EXPECT_EQ(model.ids, untouched.ids);
  EXPECT_NE(HmmModel::build(TopoMap(), p, &model), "");  // no states
}

TEST(HmmFilter, BeliefCarriesOverByIdAcrossMapChange) {
  TopoMap map;
  map.feature_names = {"x"};
  for (std::uint32_t id : {10u, 11u, 12u})
    map.states.push_back(makeState(id, 1.0 / 3.0, Eigen::VectorXd::Constant(1, id - 10.0), Eigen::MatrixXd::Identity(1, 1)));
  HmmParams p = exactParams();
  p.new_state_prior = 0.01;
  HmmFilter filter(p);
  ASSERT_EQ(filter.setMap(map), "");
  const HmmUpdate u = filter.update(scalar(1.4));
  const Eigen::VectorXd before = u.belief;  // ids 10, 11, 12
  ASSERT_GT(before[0], 0.01);
  ASSERT_GT(before[2], 0.01);

  // 11 removed, 13 added, order changed: [12, 10, 13]
  TopoMap next;
  next.feature_names = {"x"};
  next.states.push_back(makeState(12, 0.4, Eigen::VectorXd::Constant(1, 2.0), Eigen::MatrixXd::Identity(1, 1)));
  next.states.push_back(makeState(10, 0.4, Eigen::VectorXd::Constant(1, 0.0), Eigen::MatrixXd::Identity(1, 1)));
  next.states.push_back(makeState(13, 0.2, Eigen::VectorXd::Constant(1, 3.0), Eigen::MatrixXd::Identity(1, 1)));
  ASSERT_EQ(filter.setMap(next), "");
  const Eigen::VectorXd after = filter.belief();
  const double kept = before[2] + before[0];
  EXPECT_NEAR(after[0], 0.99 * before[2] / kept, 1e-14);
  EXPECT_NEAR(after[1], 0.99 * before[0] / kept, 1e-14);
  EXPECT_NEAR(after[2], 0.01, 1e-14);
  expectProbabilityVector(after);

  // The next step predicts from the carried belief (no restart from pi).
  const HmmUpdate v = filter.update(scalar(kNaN));
  EXPECT_NEAR(v.belief[2], 0.01 * 0.9 + 0.99 * 0.05, 1e-12);  // default sticky transitions

  // An invalid map is refused and changes nothing.
  TopoMap bad = next;
  bad.states[1].id = 12;  // duplicate id
  const Eigen::VectorXd kept_belief = filter.belief();
  EXPECT_NE(filter.setMap(bad), "");
  EXPECT_EQ(filter.belief(), kept_belief);
  EXPECT_EQ(filter.model().ids, (std::vector<std::uint32_t>{12, 10, 13}));
}

TEST(HmmFilter, AllBelievedStatesRemovedFallsBackToInitialBelief) {
  TopoMap map = twoStateMap();
  HmmParams p = exactParams();
  p.default_self_transition = 1.0;
  HmmFilter filter(p);
  ASSERT_EQ(filter.setMap(map), "");
  map.transitions.resize(0, 0);  // identity: the belief cannot move
  ASSERT_EQ(filter.setMap(map), "");
  // Drive all mass to id 9 until id 7 underflows to exactly 0.
  for (int k = 0; k < 2000 && filter.belief()[0] > 0.0; ++k) filter.update(scalar(40.0));
  ASSERT_EQ(filter.belief()[0], 0.0);

  TopoMap next = map;
  next.states.erase(next.states.begin() + 1);  // id 9 removed
  next.states[0].weight = 0.6;
  next.states.push_back(makeState(21, 0.4, Eigen::VectorXd::Constant(1, 9.0), Eigen::MatrixXd::Identity(1, 1)));
  ASSERT_EQ(filter.setMap(next), "");
  EXPECT_NEAR(filter.belief()[0], 0.6, 1e-15);  // pi = weights, not 0 / 0
  EXPECT_NEAR(filter.belief()[1], 0.4, 1e-15);
}

TEST(HmmFilter, ManyNewStatesShareHalfTheMass) {
  TopoMap map = twoStateMap();
  HmmParams p = exactParams();
  p.new_state_prior = 0.3;
  HmmFilter filter(p);
  ASSERT_EQ(filter.setMap(map), "");
  TopoMap next = map;
  next.transitions.resize(0, 0);
  for (std::uint32_t id : {30u, 31u, 32u, 33u}) {
    next.states.push_back(makeState(id, 0.0, Eigen::VectorXd::Constant(1, 5.0), Eigen::MatrixXd::Identity(1, 1)));
  }
  ASSERT_EQ(filter.setMap(next), "");  // 4 * 0.3 >= 1: new states get 0.5 / 4 each
  EXPECT_NEAR(filter.belief()[0], 0.25, 1e-15);
  EXPECT_NEAR(filter.belief()[5], 0.125, 1e-15);
}

TEST(HmmFilter, NoMapAndWrongSizeDoNothing) {
  HmmFilter filter;
  HmmUpdate u = filter.update(scalar(1.0));
  EXPECT_EQ(u.status, HmmUpdateStatus::kNoMap);
  EXPECT_EQ(u.best_index, -1);
  EXPECT_EQ(u.belief.size(), 0);
  ASSERT_EQ(filter.setMap(twoStateMap()), "");
  const Eigen::VectorXd before = filter.belief();
  u = filter.update(Eigen::VectorXd::Zero(3));
  EXPECT_EQ(u.status, HmmUpdateStatus::kWrongSize);
  EXPECT_EQ(filter.belief(), before);
  EXPECT_EQ(filter.steps(), 0u);
  EXPECT_STREQ(toString(HmmUpdateStatus::kWrongSize), "wrong_size");
}

TEST(HmmFilter, ExtremeObservationsNeverGiveNaN) {
  HmmFilter filter;  // default params: floors on
  ASSERT_EQ(filter.setMap(twoStateMap()), "");

  // Mahalanobis distance overflows: every emission is -inf -> prediction kept, flagged.
  HmmUpdate u = filter.update(scalar(1e300));
  EXPECT_EQ(u.status, HmmUpdateStatus::kAllUnlikely);
  expectProbabilityVector(u.belief);
  EXPECT_EQ(u.belief[0], 0.5);  // first step: the prediction is pi
  EXPECT_EQ(u.log_predictive, std::numeric_limits<double>::lowest());
  EXPECT_EQ(filter.unlikelySteps(), 1u);

  // Infinite entries are missing values.
  u = filter.update(scalar(-kInf));
  EXPECT_EQ(u.status, HmmUpdateStatus::kPredictionOnly);
  EXPECT_EQ(u.infinite_features, 1);
  EXPECT_EQ(u.observed_features, 0);

  // Finite but absurd: emissions of -5e19 nats, still a proper update.
  u = filter.update(scalar(1e10));
  EXPECT_EQ(u.status, HmmUpdateStatus::kUpdated);
  expectProbabilityVector(u.belief);
  EXPECT_TRUE(std::isfinite(u.log_predictive));
  EXPECT_LT(u.log_predictive, -1e19);

  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> exponent(-320.0, 308.0);
  std::uniform_int_distribution<int> kind(0, 5);
  for (int k = 0; k < 2000; ++k) {
    double v = std::pow(10.0, exponent(rng)) * (k % 2 ? 1.0 : -1.0);
    switch (kind(rng)) {
      case 0: v = kNaN; break;
      case 1: v = kInf; break;
      case 2: v = std::numeric_limits<double>::denorm_min(); break;
      default: break;
    }
    u = filter.update(scalar(v));
    expectProbabilityVector(u.belief);
    ASSERT_TRUE(std::isfinite(u.log_predictive));
    ASSERT_TRUE(std::isfinite(u.best_probability));
  }
  EXPECT_TRUE(std::isfinite(filter.logLikelihood()));
}

TEST(HmmFilter, EmissionFloorBoundsTheChangeOfOneObservation) {
  // Identity transitions, pi = [0.5, 0.5]; o sits on state 9 and 1000 sigma from state 7,
  // whose raw log-ratio is about -5e5; the floor limits it to -50.
  TopoMap map = twoStateMap();
  map.transitions.resize(0, 0);
  HmmParams p;
  p.default_self_transition = 1.0;
  p.transition_floor = 0.0;
  p.max_log_emission_ratio = 50.0;
  map.states[1].mean[0] = 1000.0;
  HmmFilter filter(p);
  ASSERT_EQ(filter.setMap(map), "");
  const HmmUpdate u = filter.update(scalar(1000.0));
  EXPECT_NEAR(u.belief[0] / u.belief[1], std::exp(-50.0), 1e-12 * std::exp(-50.0));
  // the predictive density is the raw one: 0.5 phi(0) (state 7 contributes e^-5e5, nothing)
  EXPECT_NEAR(u.log_predictive, std::log(0.5) - kLogSqrt2Pi, 1e-12);
}

TEST(Viterbi, MatchesBruteForceOverAllPaths) {
  const int n = 3;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    std::mt19937_64 rng(seed);
    const TopoMap map = randomMap(n, 2, &rng);
    ASSERT_EQ(map.validate(), "");
    for (int t_rows = 1; t_rows <= 6; ++t_rows) {
      const Eigen::MatrixXd obs = randomObservations(map, t_rows, &rng);
      double best = -kInf;
      std::vector<int> best_path;
      forEachPath(n, t_rows, [&](const std::vector<int>& path) {
        const double lp = pathLogProbability(map, obs, path);
        if (lp > best) {
          best = lp;
          best_path = path;
        }
      });
      const ViterbiResult r = viterbi(map, obs, exactParams());
      ASSERT_EQ(r.error, "");
      EXPECT_NEAR(r.log_probability, best, 1e-9 * std::max(1.0, std::abs(best))) << "seed " << seed << " T " << t_rows;
      EXPECT_EQ(r.path, best_path) << "seed " << seed << " T " << t_rows;
      // whatever the tie-breaking, the path returned must score what Viterbi says
      EXPECT_NEAR(pathLogProbability(map, obs, r.path), r.log_probability, 1e-9 * std::max(1.0, std::abs(best)));
    }
  }
}

TEST(Smoother, MatchesBruteForceMarginalsAndFilter) {
  const int n = 3;
  for (std::uint64_t seed = 21; seed <= 28; ++seed) {
    std::mt19937_64 rng(seed);
    const TopoMap map = randomMap(n, 2, &rng);
    const int t_rows = 5;
    const Eigen::MatrixXd obs = randomObservations(map, t_rows, &rng);
    Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(t_rows, n);
    double total = 0.0;
    forEachPath(n, t_rows, [&](const std::vector<int>& path) {
      const double p = std::exp(pathLogProbability(map, obs, path));
      total += p;
      for (int t = 0; t < t_rows; ++t) gamma(t, path[static_cast<std::size_t>(t)]) += p;
    });
    gamma /= total;
    const SmootherResult r = smooth(map, obs, exactParams());
    ASSERT_EQ(r.error, "");
    EXPECT_NEAR(r.log_likelihood, std::log(total), 1e-10);
    EXPECT_LT((r.posteriors - gamma).cwiseAbs().maxCoeff(), 1e-12) << "seed " << seed;

    // The forward filter is the smoother's last row, and its likelihood the same number.
    HmmFilter filter(exactParams());
    ASSERT_EQ(filter.setMap(map), "");
    HmmUpdate u;
    for (int t = 0; t < t_rows; ++t) u = filter.update(obs.row(t).transpose());
    EXPECT_LT((u.belief - gamma.row(t_rows - 1).transpose()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NEAR(filter.logLikelihood(), std::log(total), 1e-10);
  }
}

TEST(Viterbi, FollowsAnObviousSequenceAndHandlesBadRows) {
  const TopoMap map = twoStateMap();
  Eigen::MatrixXd obs(6, 1);
  obs << 0.0, -0.2, kNaN, 2.1, 1e300, 2.0;  // 1e300: every emission underflows
  const ViterbiResult r = viterbi(map, obs);
  ASSERT_EQ(r.error, "");
  EXPECT_EQ(r.path, (std::vector<int>{0, 0, 0, 1, 1, 1}));
  EXPECT_EQ(r.unlikely_rows, 1u);
  EXPECT_TRUE(std::isfinite(r.log_probability));

  EXPECT_NE(viterbi(map, Eigen::MatrixXd::Zero(3, 2)).error.find("columns"), std::string::npos);
  EXPECT_NE(viterbi(TopoMap(), obs).error, "");
  const ViterbiResult empty = viterbi(map, Eigen::MatrixXd(0, 1));
  EXPECT_EQ(empty.error, "");
  EXPECT_TRUE(empty.path.empty());

  // With no floor, a map whose only start state cannot emit o and cannot be left has no path.
  TopoMap stuck = map;
  stuck.states[0].weight = 1.0;
  stuck.states[1].weight = 0.0;
  stuck.transitions = Eigen::MatrixXd::Identity(2, 2);
  stuck.states[1].covariance(0, 0) = 1e300;
  // o = 1e160: state 0's squared Mahalanobis distance overflows (-inf), state 1's is 1e20.
  const Eigen::MatrixXd mid = Eigen::MatrixXd::Constant(1, 1, 1e160);
  const HmmParams p = exactParams();
  EXPECT_NE(viterbi(stuck, mid, p).error, "");
  EXPECT_NE(smooth(stuck, mid, p).error, "");
  EXPECT_EQ(viterbi(stuck, mid).error, "");  // the default floor restores a path
}

}  // namespace
}  // namespace core
}  // namespace topo_em

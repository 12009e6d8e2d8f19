// Integrated autocorrelation time and standardised residuals (autocorrelation.h), against
// hand-computable values: white noise tau = 1, AR(1) tau = (1 + phi) / (1 - phi), a series with
// each value repeated k times tau = k tau(original).
#include "topo_em/core/autocorrelation.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

using namespace topo_em::core;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// x_t = phi x_{t-1} + e_t, e_t ~ N(0, 1), started from the stationary distribution.
Eigen::VectorXd ar1(double phi, Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd x(n);
  x[0] = g(rng) / std::sqrt(1.0 - phi * phi);
  for (Eigen::Index i = 1; i < n; ++i) x[i] = phi * x[i - 1] + g(rng);
  return x;
}

Eigen::VectorXd repeatEach(const Eigen::VectorXd& x, int k) {
  Eigen::VectorXd y(x.size() * k);
  for (Eigen::Index i = 0; i < y.size(); ++i) y[i] = x[i / k];
  return y;
}

double tauOf(const Eigen::VectorXd& x) { return integratedAutocorrelationTime(x).tau; }

}  // namespace

TEST(Autocorrelation, ParamsValidate) {
  EXPECT_EQ(AutocorrelationParams().validate(), "");
  AutocorrelationParams p;
  p.window_factor = 0.5;
  EXPECT_NE(p.validate().find("window_factor"), std::string::npos);
  p = AutocorrelationParams();
  p.min_effective_observations = 0.0;
  EXPECT_NE(p.validate().find("min_effective_observations"), std::string::npos);
}

// Sokal's estimator has a standard deviation ~ tau sqrt(2 (2K + 1) / n), K ~ 5 tau: 0.03 for
// white noise at n = 20,000 (K = 5) and 0.39 (4 %) for phi = 0.8 at n = 100,000 (K ~ 45). The
// tolerances are ~3 of those (the seeds are fixed, so these runs are deterministic).
TEST(Autocorrelation, WhiteNoiseIsOne) {
  const AutocorrelationEstimate e = integratedAutocorrelationTime(ar1(0.0, 20000, 1));
  EXPECT_NEAR(e.tau_unclamped, 1.0, 0.1);
  EXPECT_GE(e.tau, 1.0);
  EXPECT_LT(e.tau, 1.1);
  EXPECT_TRUE(e.window_reached);
  EXPECT_EQ(e.usable_columns, 1);
}

TEST(Autocorrelation, Ar1IsOnePlusPhiOverOneMinusPhi) {
  EXPECT_NEAR(tauOf(ar1(0.8, 100000, 2)), 9.0, 0.9);  // (1 + 0.8) / (1 - 0.8)
  EXPECT_NEAR(tauOf(ar1(0.5, 100000, 3)), 3.0, 0.3);  // (1 + 0.5) / (1 - 0.5)
  EXPECT_NEAR(tauOf(ar1(0.9, 100000, 4)), 19.0, 2.5);  // (1 + 0.9) / (1 - 0.9)
}

// Each value k times in a row: rho(j) = 1 - j / k for j < k on white noise, so tau = 1 + 2
// sum_{j<k} (1 - j/k) = k exactly; on a correlated series tau -> k tau(original) as tau grows.
TEST(Autocorrelation, RepeatingEachValueKTimesMultipliesTauByK) {
  const Eigen::VectorXd white = ar1(0.0, 10000, 5);
  EXPECT_NEAR(tauOf(repeatEach(white, 4)), 4.0, 0.4);
  const Eigen::VectorXd ar = ar1(0.8, 20000, 6);
  const double tau = tauOf(ar);
  EXPECT_NEAR(tauOf(repeatEach(ar, 5)) / (5.0 * tau), 1.0, 0.1);
}

TEST(Autocorrelation, MissingValuesAreGapsNotZeros) {
  Eigen::VectorXd x = ar1(0.8, 100000, 7);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double r = u(rng);
    if (r < 0.2) x[i] = kNaN;                                             // 20 % missing
    else if (r < 0.21) x[i] = std::numeric_limits<double>::infinity();   // and 1 % +Inf
  }
  const double tau = tauOf(x);
  EXPECT_TRUE(std::isfinite(tau));
  EXPECT_NEAR(tau, 9.0, 1.2);
}

TEST(Autocorrelation, ConstantShortAndEmptySeriesAreOneAndNeverNaN) {
  for (const Eigen::VectorXd& x :
       {Eigen::VectorXd(Eigen::VectorXd::Constant(500, 3.25)), Eigen::VectorXd(Eigen::VectorXd::Zero(500)),
        Eigen::VectorXd(Eigen::VectorXd::LinSpaced(5, 0.0, 1.0)),  // fewer than min_length values
        Eigen::VectorXd(Eigen::VectorXd::Constant(500, kNaN)), Eigen::VectorXd()}) {
    const AutocorrelationEstimate e = integratedAutocorrelationTime(x);
    EXPECT_EQ(e.tau, 1.0) << x.size();
    EXPECT_EQ(e.tau_unclamped, 1.0);
    EXPECT_EQ(e.usable_columns, 0);
  }
  // A constant column beside a correlated one does not pull the mean.
  Eigen::MatrixXd two(100000, 2);
  two.col(0) = ar1(0.8, 100000, 9);
  two.col(1).setConstant(7.0);
  EXPECT_NEAR(integratedAutocorrelationTime(two).tau, 9.0, 0.9);
  EXPECT_EQ(integratedAutocorrelationTime(two).usable_columns, 1);
}

// Columns are averaged weighted by their observed values: (1 + 9) / 2 with both complete;
// with half of the white column missing, (0.5 * 1 + 1 * 9) / 1.5 = 6.33.
TEST(Autocorrelation, ColumnsAreAveragedByObservedValues) {
  Eigen::MatrixXd z(100000, 2);
  z.col(0) = ar1(0.0, 100000, 10);
  z.col(1) = ar1(0.8, 100000, 11);
  EXPECT_NEAR(integratedAutocorrelationTime(z).tau, 5.0, 0.5);
  for (Eigen::Index i = 0; i < z.rows(); i += 2) z(i, 0) = kNaN;
  EXPECT_NEAR(integratedAutocorrelationTime(z).tau, (0.5 * 1.0 + 9.0) / 1.5, 0.6);
}

// A random walk has no finite tau: the window is not reached, and the clamp keeps
// n / tau >= min_effective_observations (10): tau <= 100 for n = 1000.
TEST(Autocorrelation, ClampedToLeaveTenEffectiveObservations) {
  std::mt19937_64 rng(12);
  std::normal_distribution<double> g;
  Eigen::VectorXd walk(1000);
  walk[0] = 0.0;
  for (Eigen::Index i = 1; i < walk.size(); ++i) walk[i] = walk[i - 1] + g(rng);
  const AutocorrelationEstimate e = integratedAutocorrelationTime(walk);
  EXPECT_FALSE(e.window_reached);
  EXPECT_LE(e.tau, 100.0);
  EXPECT_GE(e.tau, 1.0);
  EXPECT_LE(e.window, 250);  // the largest lag summed: n / 4
}

// Hand-computed: state 0 N((1, 2), [[4, 2], [2, 2]]), L = [[2, 0], [1, 1]]; o = (5, 5): d = (4, 3),
// z = (4 / 2, (3 - 1 * 2) / 1) = (2, 1). With the first feature missing, z_2 = 3 / sqrt(2).
// State 1 N((10, 10), diag(1, 9)): o = (12, 4) -> (2, -2). Each row against its MAP state.
TEST(Autocorrelation, StandardisedResidualsWhitenByTheMapState) {
  Mixture mix;
  mix.weights = Eigen::Vector2d(0.5, 0.5);
  mix.means = {Eigen::Vector2d(1, 2), Eigen::Vector2d(10, 10)};
  Eigen::Matrix2d r0, r1;
  r0 << 4, 2, 2, 2;
  r1 << 1, 0, 0, 9;
  mix.covariances = {r0, r1};
  Eigen::MatrixXd x(4, 2), resp(4, 2);
  x << 5, 5, kNaN, 5, 12, 4, kNaN, kNaN;
  resp << 0.9, 0.1, 0.6, 0.4, 0.2, 0.8, 0.5, 0.5;
  const Eigen::MatrixXd z = standardisedResiduals(x, mix, resp);
  ASSERT_EQ(z.rows(), 4);
  ASSERT_EQ(z.cols(), 2);
  EXPECT_NEAR(z(0, 0), 2.0, 1e-12);
  EXPECT_NEAR(z(0, 1), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(z(1, 0)));
  EXPECT_NEAR(z(1, 1), 3.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(z(2, 0), 2.0, 1e-12);
  EXPECT_NEAR(z(2, 1), -2.0, 1e-12);
  EXPECT_TRUE(std::isnan(z(3, 0)));
  EXPECT_TRUE(std::isnan(z(3, 1)));
  // Sizes that do not agree: empty.
  EXPECT_EQ(standardisedResiduals(x, mix, Eigen::MatrixXd(3, 2)).size(), 0);
}

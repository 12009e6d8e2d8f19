// Fixed-N EM (em.h): E-step, M-step, stopping rule, missing data, degenerate data, entropies.
#include "topo_em/core/em.h"
#include "topo_em/core/gaussian.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <gtest/gtest.h>

using namespace topo_em::core;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kPi = 3.14159265358979323846;

double normalPdf(double x, double mu, double var) {
  return std::exp(-0.5 * (x - mu) * (x - mu) / var) / std::sqrt(2.0 * kPi * var);
}

Mixture mixture1d(double c1, double mu1, double v1, double mu2, double v2) {
  Mixture m;
  m.weights = Eigen::Vector2d(c1, 1.0 - c1);
  m.means = {Eigen::VectorXd::Constant(1, mu1), Eigen::VectorXd::Constant(1, mu2)};
  m.covariances = {Eigen::MatrixXd::Constant(1, 1, v1), Eigen::MatrixXd::Constant(1, 1, v2)};
  return m;
}

// Three 2-D places: means (0,0), (6,1), (2,7); covariances below; weights 0.5/0.3/0.2.
struct ThreePlaces {
  std::vector<Eigen::Vector2d> mu{{0, 0}, {6, 1}, {2, 7}};
  std::vector<Eigen::Matrix2d> cov;
  Eigen::Vector3d weight{0.5, 0.3, 0.2};
  ThreePlaces() {
    Eigen::Matrix2d a, b, c;
    a << 1.0, 0.3, 0.3, 0.5;
    b << 0.4, -0.1, -0.1, 0.8;
    c << 0.6, 0.0, 0.0, 0.6;
    cov = {a, b, c};
  }
  Eigen::MatrixXd sample(int t, std::uint64_t seed) const {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u;
    Eigen::MatrixXd x(t, 2);
    for (int i = 0; i < t; ++i) {
      const double r = u(rng);
      const int c = r < weight[0] ? 0 : (r < weight[0] + weight[1] ? 1 : 2);
      const Eigen::Matrix2d l = cov[static_cast<std::size_t>(c)].llt().matrixL();
      const Eigen::Vector2d z(g(rng), g(rng));
      x.row(i) = (mu[static_cast<std::size_t>(c)] + l * z).transpose();
    }
    return x;
  }
  // A start that EM must still move: means off by ~1, unit covariances, equal weights.
  Mixture start() const {
    Mixture m;
    m.weights = Eigen::Vector3d::Constant(1.0 / 3.0);
    m.means = {Eigen::Vector2d(1, -1), Eigen::Vector2d(5, 2), Eigen::Vector2d(3, 6)};
    for (int j = 0; j < 3; ++j) m.covariances.push_back(Eigen::Matrix2d::Identity());
    return m;
  }
};

// Textbook EM in feature units, written independently of em.cpp (eqs. 7-10).
Mixture plainEmStep(const Eigen::MatrixXd& x, const Mixture& mix) {
  const int n = mix.numStates();
  const Eigen::Index t = x.rows();
  Eigen::MatrixXd w(t, n);
  for (Eigen::Index i = 0; i < t; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::VectorXd d = x.row(i).transpose() - mix.means[static_cast<std::size_t>(j)];
      const Eigen::MatrixXd& r = mix.covariances[static_cast<std::size_t>(j)];
      const double q = d.dot(r.inverse() * d);
      w(i, j) = mix.weights[j] * std::exp(-0.5 * q) / std::sqrt(std::pow(2 * kPi, static_cast<double>(x.cols())) * r.determinant());
    }
    w.row(i) /= w.row(i).sum();
  }
  Mixture out;
  out.weights = w.colwise().sum().transpose() / static_cast<double>(t);
  for (int j = 0; j < n; ++j) {
    const double nj = w.col(j).sum();
    const Eigen::VectorXd mu = (x.transpose() * w.col(j)) / nj;
    Eigen::MatrixXd r = Eigen::MatrixXd::Zero(x.cols(), x.cols());
    for (Eigen::Index i = 0; i < t; ++i) {
      const Eigen::VectorXd d = x.row(i).transpose() - mu;
      r += w(i, j) * d * d.transpose();
    }
    out.means.push_back(mu);
    out.covariances.push_back(r / nj);
  }
  return out;
}

bool bitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

void expectFiniteSpd(const EmResult& r) {
  EXPECT_EQ(r.mixture.validate(), "");
  EXPECT_TRUE(r.responsibilities.allFinite());
  EXPECT_TRUE(std::isfinite(r.report.log_likelihood));
  for (Eigen::Index i = 0; i < r.responsibilities.rows(); ++i)
    EXPECT_NEAR(r.responsibilities.row(i).sum(), 1.0, 1e-12);
}

}  // namespace

TEST(EmParams, ValidateNamesTheProblem) {
  EXPECT_EQ(EmParams().validate(), "");
  EmParams p;
  p.stability_window = 0;
  EXPECT_NE(p.validate().find("stability_window"), std::string::npos);
  p = EmParams();
  p.feature_resolution = Eigen::Vector2d(0.1, -1.0);
  EXPECT_NE(p.validate().find("feature_resolution"), std::string::npos);
}

// The floor's bounds (derived in em.h at kMinResolutionFraction) and the usable range.
TEST(EmParams, ResolutionFractionAndFeatureBoundsLimits) {
  EmParams p;
  for (const double f : {kMinResolutionFraction, 0.2, kMaxResolutionFraction}) {
    p.resolution_fraction = f;
    EXPECT_EQ(p.validate(), "") << f;
  }
  for (const double f : {2.2250738585072014e-308, 0.99e-6, 1.01e6, std::numeric_limits<double>::infinity(), kNaN}) {
    p.resolution_fraction = f;
    EXPECT_NE(p.validate().find("resolution_fraction"), std::string::npos) << f;
  }
  p = EmParams();
  p.feature_resolution = Eigen::Vector2d(0.5, 1e101);
  EXPECT_NE(p.validate().find("feature_resolution"), std::string::npos);

  EXPECT_TRUE(usableFeatureBounds(Eigen::Vector2d(-1e100, 0), Eigen::Vector2d(1e100, 1e-100), 2));
  EXPECT_FALSE(usableFeatureBounds(Eigen::Vector2d(-1e100, 0), Eigen::Vector2d(1e100, 1e-100), 3));
  EXPECT_FALSE(usableFeatureBounds(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0.99e-100), 2));
  EXPECT_FALSE(usableFeatureBounds(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1.01e100), 2));
  EXPECT_FALSE(usableFeatureBounds(Eigen::Vector2d(0, kNaN), Eigen::Vector2d(1, 1), 2));
  EXPECT_FALSE(usableFeatureBounds(Eigen::Vector2d(0, 2), Eigen::Vector2d(1, 1), 2));
  // Bounds [0, 10]: ten spans either side are used, beyond is not; without bounds, |v| <= 1e100.
  EXPECT_TRUE(inUsableRange(-100.0, true, 0.0, 10.0));
  EXPECT_TRUE(inUsableRange(110.0, true, 0.0, 10.0));
  EXPECT_FALSE(inUsableRange(-100.000001, true, 0.0, 10.0));
  EXPECT_FALSE(inUsableRange(110.000001, true, 0.0, 10.0));
  EXPECT_TRUE(inUsableRange(-1e100, false, 0.0, 0.0));
  EXPECT_FALSE(inUsableRange(1.0000001e100, false, 0.0, 0.0));
  EXPECT_FALSE(inUsableRange(kNaN, false, 0.0, 0.0));
}

// Two states in 1-D: c = (0.3, 0.7), mu = (0, 2), sigma^2 = (1, 4); w_ij by hand from (7).
TEST(EStep, HandComputedTwoStates1d) {
  const Mixture mix = mixture1d(0.3, 0.0, 1.0, 2.0, 4.0);
  Eigen::MatrixXd x(4, 1);
  x << -1.0, 0.0, 1.0, 3.0;
  const EmData data(x);
  double ll = 0.0;
  const Eigen::MatrixXd w = ExpectationMaximization().responsibilities(data, mix, &ll);
  double ll_hand = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double a = 0.3 * normalPdf(x(i, 0), 0.0, 1.0), b = 0.7 * normalPdf(x(i, 0), 2.0, 4.0);
    EXPECT_NEAR(w(i, 0), a / (a + b), 1e-13) << "row " << i;
    EXPECT_NEAR(w(i, 1), b / (a + b), 1e-13) << "row " << i;
    ll_hand += std::log(a + b);
  }
  // x = 1: a = 0.3 e^-0.5 / sqrt(2 pi) = 0.07259122, b = 0.7 e^-0.125 / (2 sqrt(2 pi)) = 0.12322286.
  EXPECT_NEAR(w(2, 0), 0.07259122 / (0.07259122 + 0.12322286), 1e-7);
  EXPECT_NEAR(w(2, 0), 0.3707150, 1e-7);
  EXPECT_NEAR(ll, ll_hand, 1e-12);
  const Eigen::VectorXd w1 = ExpectationMaximization::responsibilities(mix, Eigen::VectorXd::Constant(1, 1.0));
  EXPECT_NEAR(w1[0], w(2, 0), 1e-13);
}

// Far from both states the densities underflow to 0; the log domain still gives the ratio:
// log(w1/w2) = log(0.3/0.7) - x^2/2 + (x-2)^2/8 + log 2, i.e. w1 = 0 to double precision.
TEST(EStep, LogDomainNeverZeroOverZero) {
  const Mixture mix = mixture1d(0.3, 0.0, 1.0, 2.0, 4.0);
  Eigen::MatrixXd x(2, 1);
  x << 1e6, -1e6;
  const Eigen::MatrixXd w = ExpectationMaximization().responsibilities(EmData(x), mix);
  ASSERT_TRUE(w.allFinite());
  EXPECT_EQ(w(0, 1), 1.0);
  EXPECT_EQ(w(1, 1), 1.0);
  // Close enough that both are representable: x = 40 gives log(w1/w2) = -689.84.
  const double xs = 40.0;
  const double lr = std::log(0.3 / 0.7) - xs * xs / 2 + (xs - 2) * (xs - 2) / 8 + std::log(2.0);
  const Eigen::VectorXd w1 = ExpectationMaximization::responsibilities(mix, Eigen::VectorXd::Constant(1, xs));
  EXPECT_NEAR(std::log(w1[0]) - std::log(w1[1]), lr, 1e-9);
}

// One iteration = E-step from the initial mixture then (8), (9), (10), checked by hand on 5 points.
// One observation 1e40 standard deviations from three states of equal mean and variance:
// the log-densities, ~-5e79, are equal to the last bit, so (7) gives the prior c_j exactly.
// exp(logp - logSumExp(logp)) gave (1, 1, 1): log 3 and log c_j were lost in rounding.
TEST(EStep, ObservationFarFromEveryStateGetsThePrior) {
  Mixture mix;
  mix.weights = Eigen::Vector3d(0.2, 0.3, 0.5);
  for (int j = 0; j < 3; ++j) {
    mix.means.push_back(Eigen::VectorXd::Constant(1, 1.0));
    mix.covariances.push_back(Eigen::MatrixXd::Constant(1, 1, 2.0));
  }
  const Eigen::VectorXd w = ExpectationMaximization::responsibilities(mix, Eigen::VectorXd::Constant(1, 1e40));
  ASSERT_EQ(w.size(), 3);
  EXPECT_NEAR(w.sum(), 1.0, 1e-15);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(w[j], mix.weights[j], 1e-15) << j;
  // Different means: 1e40 - 1 and 1e40 + 1 are the same double as 1e40, so still the prior;
  // and a finite value beyond kMaxFeatureMagnitude is not used at all (nothing observed).
  mix.means[2][0] = -1.0;
  EXPECT_NEAR(ExpectationMaximization::responsibilities(mix, Eigen::VectorXd::Constant(1, 1e40))[2], 0.5, 1e-15);
  EXPECT_NEAR(ExpectationMaximization::responsibilities(mix, Eigen::VectorXd::Constant(1, 1e300))[2], 0.5, 1e-15);
}

TEST(MStep, EquationsOnTinyData) {
  Eigen::MatrixXd x(5, 2);
  x << 0.0, 0.0, 1.0, 0.5, 0.2, 1.0, 4.0, 4.0, 5.0, 3.5;
  Mixture init;
  init.weights = Eigen::Vector2d(0.5, 0.5);
  init.means = {Eigen::Vector2d(0.5, 0.5), Eigen::Vector2d(4.0, 4.0)};
  init.covariances = {Eigen::Matrix2d::Identity(), 2.0 * Eigen::Matrix2d::Identity()};
  EmParams p;
  p.max_iterations = 1;
  const EmData data(x);
  const EmResult r = ExpectationMaximization(p).fit(data, init);
  EXPECT_EQ(r.report.iterations, 1);
  const Eigen::MatrixXd w = ExpectationMaximization(p).responsibilities(data, init);
  for (int j = 0; j < 2; ++j) {
    const double nj = w.col(j).sum();
    EXPECT_NEAR(r.mixture.weights[j], nj / 5.0, 1e-14);  // (10), lambda = t
    const Eigen::Vector2d mu = x.transpose() * w.col(j) / nj;  // (8)
    EXPECT_LT((r.mixture.means[static_cast<std::size_t>(j)] - mu).norm(), 1e-13);
    Eigen::Matrix2d rj = Eigen::Matrix2d::Zero();  // (9)
    for (int i = 0; i < 5; ++i) rj += w(i, j) * (x.row(i).transpose() - mu) * (x.row(i).transpose() - mu).transpose();
    rj /= nj;
    EXPECT_LT((r.mixture.covariances[static_cast<std::size_t>(j)] - rj).norm(), 1e-13);
  }
  // State 0 owns the first three points almost surely: mu_0 = (0.4, 0.5) to ~1e-3.
  EXPECT_NEAR(r.mixture.means[0][0], 0.4, 2e-3);
  EXPECT_NEAR(r.mixture.means[0][1], 0.5, 2e-3);
}

TEST(Em, RecoversThreeGaussians) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(3000, 11);
  const EmResult r = ExpectationMaximization().fit(EmData(x), tp.start());
  expectFiniteSpd(r);
  EXPECT_TRUE(r.report.converged);
  EXPECT_FALSE(r.report.hit_iteration_cap);
  // Standard errors at 600-1500 points per place are <= 0.04 on means; 0.15 is ~4 sigma.
  for (int j = 0; j < 3; ++j) {
    const auto js = static_cast<std::size_t>(j);
    EXPECT_LT((r.mixture.means[js] - tp.mu[js]).norm(), 0.15) << "state " << j;
    EXPECT_LT((r.mixture.covariances[js] - tp.cov[js]).cwiseAbs().maxCoeff(), 0.15) << "state " << j;
    EXPECT_NEAR(r.mixture.weights[j], tp.weight[j], 0.03) << "state " << j;
  }
}

TEST(Em, CompleteDataEqualsPlainEm) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(600, 5);
  EmParams p;
  p.max_iterations = 25;
  p.delta_threshold = 0.0;
  const EmData data(x);
  const EmResult fast = ExpectationMaximization(p).fit(data, tp.start());
  EmParams pg = p;
  pg.use_complete_fast_path = false;
  const EmResult general = ExpectationMaximization(pg).fit(data, tp.start());
  EXPECT_TRUE(fast.report.hit_iteration_cap);
  EXPECT_EQ(fast.report.iterations, 25);
  // The incomplete-data code on complete rows (Ghahramani-Jordan with nothing missing) and the
  // block kernel differ only in summation order and exp implementation.
  EXPECT_LT((fast.responsibilities - general.responsibilities).cwiseAbs().maxCoeff(), 1e-11);
  Mixture ref = tp.start();
  for (int k = 0; k < 25; ++k) ref = plainEmStep(x, ref);
  for (int j = 0; j < 3; ++j) {
    const auto js = static_cast<std::size_t>(j);
    EXPECT_LT((fast.mixture.means[js] - ref.means[js]).norm(), 1e-10);
    EXPECT_LT((general.mixture.means[js] - ref.means[js]).norm(), 1e-10);
    EXPECT_LT((fast.mixture.covariances[js] - ref.covariances[js]).norm(), 1e-10);
    EXPECT_NEAR(fast.mixture.weights[j], ref.weights[j], 1e-12);
  }
  EXPECT_NEAR(fast.report.log_likelihood, general.report.log_likelihood, 1e-8);
}

// The block kernels (fixed M up to 8, a generic loop above: M = 9) against the general
// missing-pattern code on complete rows, at t around the 256-row block edge, alone and followed
// by incomplete rows (these then start inside a block and straddle the next edge). Three
// overlapping places, so that responsibilities are far from 0 and 1 and every state moves.
TEST(Em, FastAndGeneralPathsAgreeAroundTheBlockEdge) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  for (const int m : {3, 5, 9})
    for (const int t : {255, 256, 257, 513})
      for (const int incomplete : {0, 70}) {
        SCOPED_TRACE("M " + std::to_string(m) + " t " + std::to_string(t) + " incomplete " + std::to_string(incomplete));
        Eigen::MatrixXd x(t + incomplete, m);
        for (Eigen::Index i = 0; i < x.rows(); ++i)
          for (int k = 0; k < m; ++k) x(i, k) = g(rng) + 1.5 * static_cast<double>((i + k) % 3);
        // Rows t.. lose one feature or two (M - 1 at most), several patterns.
        for (int r = 0; r < incomplete; ++r) {
          x(t + r, r % m) = kNaN;
          if (r % 3 == 0) x(t + r, (r / 3 + 1) % m) = kNaN;
        }
        Mixture init;
        init.weights = Eigen::Vector3d(0.2, 0.3, 0.5);
        for (int j = 0; j < 3; ++j) {
          init.means.push_back(Eigen::VectorXd::Constant(m, 0.4 + 1.2 * j));
          init.covariances.push_back(2.0 * Eigen::MatrixXd::Identity(m, m));
        }
        EmParams p;
        p.max_iterations = 12;
        p.delta_threshold = 0.0;  // every run does 12 iterations
        const EmData data(x);
        ASSERT_EQ(data.incompleteRows(), static_cast<std::size_t>(incomplete));
        const EmResult fast = ExpectationMaximization(p).fit(data, init);
        p.use_complete_fast_path = false;
        const EmResult general = ExpectationMaximization(p).fit(data, init);
        expectFiniteSpd(fast);
        expectFiniteSpd(general);
        ASSERT_EQ(fast.report.iterations, 12);
        ASSERT_EQ(general.report.iterations, 12);
        // Both move far from the start (the comparison is not of two unmoved mixtures) ...
        EXPECT_GT((fast.mixture.means[0] - init.means[0]).norm(), 0.1);
        // ... and differ only in summation order and exp implementation.
        EXPECT_LT((fast.responsibilities - general.responsibilities).cwiseAbs().maxCoeff(), 1e-10);
        for (std::size_t j = 0; j < 3; ++j) {
          EXPECT_LT((fast.mixture.means[j] - general.mixture.means[j]).cwiseAbs().maxCoeff(), 1e-10) << j;
          EXPECT_LT((fast.mixture.covariances[j] - general.mixture.covariances[j]).cwiseAbs().maxCoeff(), 1e-10) << j;
          EXPECT_NEAR(fast.mixture.weights[static_cast<Eigen::Index>(j)], general.mixture.weights[static_cast<Eigen::Index>(j)], 1e-12) << j;
        }
        EXPECT_NEAR(fast.report.log_likelihood, general.report.log_likelihood, 1e-11 * std::abs(general.report.log_likelihood));
        // delta is summed in float (the ring): the same to float rounding.
        EXPECT_NEAR(fast.report.delta, general.report.delta, 1e-5 * general.report.delta);
        EXPECT_GT(general.report.delta, 0.0);
        // The two share the per-block kernels: textbook EM, written apart, checks those.
        if (incomplete == 0) {
          Mixture ref = init;
          for (int k = 0; k < 12; ++k) ref = plainEmStep(x, ref);
          for (std::size_t j = 0; j < 3; ++j) {
            EXPECT_LT((fast.mixture.means[j] - ref.means[j]).cwiseAbs().maxCoeff(), 1e-10) << j;
            EXPECT_LT((fast.mixture.covariances[j] - ref.covariances[j]).cwiseAbs().maxCoeff(), 1e-10) << j;
          }
        }
      }
}

TEST(Em, ThirtyPercentMissingStillRecovers) {
  const ThreePlaces tp;
  Eigen::MatrixXd x = tp.sample(4000, 21);
  std::mt19937_64 rng(99);
  std::bernoulli_distribution drop(0.3);
  std::size_t removed = 0;
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    for (Eigen::Index k = 0; k < x.cols(); ++k)
      if (drop(rng)) {
        x(i, k) = kNaN;
        ++removed;
      }
  const EmData data(x);
  const EmResult r = ExpectationMaximization().fit(data, tp.start());
  expectFiniteSpd(r);
  EXPECT_EQ(r.report.missing_values + 2 * r.report.dropped_observations, removed);
  EXPECT_GT(r.report.incomplete_observations, 1500u);
  EXPECT_GT(r.report.dropped_observations, 250u);  // ~9 % of rows lose both features
  for (int j = 0; j < 3; ++j) {
    const auto js = static_cast<std::size_t>(j);
    EXPECT_LT((r.mixture.means[js] - tp.mu[js]).norm(), 0.2) << "state " << j;
    EXPECT_LT((r.mixture.covariances[js] - tp.cov[js]).cwiseAbs().maxCoeff(), 0.2) << "state " << j;
    EXPECT_NEAR(r.mixture.weights[j], tp.weight[j], 0.04) << "state " << j;
  }
  // Dropped rows get the prior c_j.
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    if (std::isnan(x(i, 0)) && std::isnan(x(i, 1))) {
      EXPECT_NEAR((r.responsibilities.row(i).transpose() - r.mixture.weights).norm(), 0.0, 1e-15);
      break;
    }
}

// Imputing the mean instead of the conditional expectation shrinks the covariances; the
// conditional-expectation M-step keeps them. Place 0 has correlation 0.3/sqrt(0.5) = 0.42.
TEST(Em, MissingUsesConditionalNotMeanImputation) {
  const ThreePlaces tp;
  Eigen::MatrixXd x = tp.sample(4000, 23);
  std::mt19937_64 rng(3);
  std::bernoulli_distribution drop(0.3);
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    if (drop(rng)) x(i, 1) = kNaN;
  const EmResult r = ExpectationMaximization().fit(EmData(x), tp.start());
  EXPECT_NEAR(r.mixture.covariances[0](1, 1), tp.cov[0](1, 1), 0.07);
  EXPECT_NEAR(r.mixture.covariances[0](0, 1), tp.cov[0](0, 1), 0.07);
}

TEST(Em, InfIsMissingAndCounted) {
  const ThreePlaces tp;
  Eigen::MatrixXd x = tp.sample(500, 8);
  x(3, 0) = std::numeric_limits<double>::infinity();
  x(7, 1) = -std::numeric_limits<double>::infinity();
  x(9, 0) = kNaN;
  const EmResult r = ExpectationMaximization().fit(EmData(x), tp.start());
  expectFiniteSpd(r);
  EXPECT_EQ(r.report.non_finite_values, 2u);
  EXPECT_EQ(r.report.missing_values, 3u);
  EXPECT_EQ(r.report.incomplete_observations, 3u);
}

// Finite values EM cannot use (em.h "Usable values") are missing, counted apart from +-Inf.
// Here -1.8e308 and 2.5e299 made the squared deviations, so the standard deviations, +Inf (two
// -1.8e308 make the centre -Inf: test_fuzz_regressions). Values at the limit, +-1e100, are used
// and stay finite throughout.
TEST(EmData, ValuesBeyondTheUsableRangeAreMissingAndCounted) {
  const ThreePlaces tp;
  Eigen::MatrixXd x = tp.sample(500, 8);
  x(0, 0) = -std::numeric_limits<double>::max();
  x(0, 1) = -std::numeric_limits<double>::max();  // nothing left: dropped
  x(1, 1) = 2.5e299;
  x(2, 0) = 1.0000001e100;
  x(3, 0) = std::numeric_limits<double>::infinity();
  EmData data(x);
  EXPECT_EQ(data.outOfRangeValues(), 4u);
  EXPECT_EQ(data.nonFiniteValues(), 1u);
  EXPECT_EQ(data.droppedRows(), 1u);
  EXPECT_EQ(data.incompleteRows(), 3u);
  EXPECT_TRUE(data.center().allFinite() && data.scale().allFinite());
  EmResult r = ExpectationMaximization().fit(data, tp.start());
  expectFiniteSpd(r);
  EXPECT_EQ(r.report.out_of_range_values, 4u);
  // The other 496 rows are unchanged: the places are still found (as RecoversThreeGaussians).
  for (std::size_t j = 0; j < 3; ++j) EXPECT_LT((r.mixture.means[j] - tp.mu[j]).norm(), 0.3) << j;

  // With bounds [-10, 10]^2: 210 is just inside ten spans above, 210.001 is not.
  x = tp.sample(500, 8);
  x(0, 0) = 210.0;
  x(1, 1) = 210.001;
  data = EmData(x, Eigen::Vector2d(-10, -10), Eigen::Vector2d(10, 10));
  EXPECT_EQ(data.outOfRangeValues(), 1u);
  EXPECT_EQ(data.incompleteRows(), 1u);

  // Two places at -1e100 and +1e100, the largest magnitude used: all finite, in feature units.
  Eigen::MatrixXd far(200, 1);
  for (Eigen::Index i = 0; i < far.rows(); ++i) far(i, 0) = (i % 2 ? 1e100 : -1e100) * (1.0 - 1e-3 * static_cast<double>(i % 7));
  const EmData fd(far);
  EXPECT_EQ(fd.outOfRangeValues(), 0u);
  Mixture two;
  two.weights = Eigen::Vector2d(0.5, 0.5);
  two.means = {Eigen::VectorXd::Constant(1, -0.9e100), Eigen::VectorXd::Constant(1, 0.9e100)};
  two.covariances = {Eigen::MatrixXd::Constant(1, 1, 1e198), Eigen::MatrixXd::Constant(1, 1, 1e198)};
  r = ExpectationMaximization().fit(fd, two);
  expectFiniteSpd(r);
  EXPECT_NEAR(r.mixture.means[0][0], -0.997e100, 1e-3 * 1e100);
  EXPECT_NEAR(r.mixture.means[1][0], 0.997e100, 1e-3 * 1e100);
  EXPECT_TRUE(std::isfinite(r.report.log_likelihood));
}

TEST(StoppingRule, DeltaOverLastLIterations) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(200, 4);
  const EmData data(x);
  // A start far from the answer, so that w still moves in the first iterations.
  Mixture start = tp.start();
  start.means = {Eigen::Vector2d(2, 2), Eigen::Vector2d(3, 2), Eigen::Vector2d(2, 3)};
  EmParams p;
  p.delta_threshold = 0.0;
  p.max_iterations = 5;
  const EmResult r5 = ExpectationMaximization(p).fit(data, start);
  EXPECT_TRUE(r5.report.hit_iteration_cap);
  EXPECT_FALSE(r5.report.converged);
  // w(k) is the final E-step of a k-iteration run; the fifth iteration (k = 4, 0-based)
  // compares w(4) with w(3), w(2), w(1) (L = 3), eq. (11) summed over states, eq. (12).
  std::vector<Eigen::MatrixXd> w;
  for (int k = 1; k <= 4; ++k) {
    p.max_iterations = k;
    w.push_back(ExpectationMaximization(p).fit(data, start).responsibilities);
  }
  const double delta = (w[3] - w[2]).cwiseAbs().sum() + (w[3] - w[1]).cwiseAbs().sum() + (w[3] - w[0]).cwiseAbs().sum();
  EXPECT_GT(delta, 1.0);
  // The ring keeps w in float: relative error 6e-8 on entries summing to L t = 600.
  EXPECT_NEAR(r5.report.delta, delta, 4e-5);
  // A threshold no delta can exceed (delta <= 2 L t): stabilised at the first check, k = L.
  EmParams q;
  q.delta_threshold = 10.0;
  const EmResult rq = ExpectationMaximization(q).fit(data, tp.start());
  EXPECT_TRUE(rq.report.converged);
  EXPECT_EQ(rq.report.iterations, q.stability_window + 1);
}

TEST(Degenerate, AllObservationsIdentical) {
  Eigen::MatrixXd x = Eigen::MatrixXd::Constant(300, 3, 2.5);
  const Eigen::Vector3d lo(0, 0, 0), hi(10, 10, 10);
  const EmData data(x, lo, hi);
  EXPECT_DOUBLE_EQ(data.scale()[0], 5.0);  // no spread: half the sensor range
  const Mixture init = ExpectationMaximization::paperInitialisation(3, lo, hi, data, 1);
  const EmResult r = ExpectationMaximization().fit(data, init);
  expectFiniteSpd(r);
  EXPECT_GT(r.report.covariance_floors, 0u);
  // The floor is resolution_fraction * scale = 5e-3 per feature: R >= (5e-3)^2 I.
  for (const Eigen::MatrixXd& c : r.mixture.covariances) {
    EXPECT_GE(c.diagonal().minCoeff(), 0.99 * 25e-6);
    EXPECT_LT(c.diagonal().maxCoeff(), 1e-3);
  }
}

TEST(Degenerate, ConstantFeatureCollinearFeaturesAndScales) {
  const ThreePlaces tp;
  const Eigen::MatrixXd base = tp.sample(1000, 31);
  Eigen::MatrixXd x(1000, 5);
  x.col(0) = base.col(0);                          // [m^2]
  x.col(1) = (1e8 + 1e4 * base.col(1).array()).matrix();             // [m^4], huge offset and scale
  x.col(2) = Eigen::VectorXd::Constant(1000, 7.0); // constant
  x.col(3) = (2.0 * base.col(0).array() + 1.0).matrix();             // collinear with column 0
  x.col(4) = base.col(0) - 1e-4 * base.col(1);     // nearly collinear
  Eigen::VectorXd lo(5), hi(5);
  lo << -10, 0, 0, -20, -10;
  hi << 10, 2e8, 20, 20, 10;
  const EmData data(x, lo, hi);
  const Mixture init = ExpectationMaximization::paperInitialisation(3, lo, hi, data, 4);
  const EmResult r = ExpectationMaximization().fit(data, init);
  expectFiniteSpd(r);
  EXPECT_GT(r.report.covariance_floors, 0u);
  // Through the feature units, the 3 places are still told apart by the m^4 feature.
  Mixture good;
  good.weights = Eigen::Vector3d::Constant(1.0 / 3.0);
  for (int j = 0; j < 3; ++j) {
    Eigen::VectorXd mu(5);
    const Eigen::Vector2d& b = tp.mu[static_cast<std::size_t>(j)];
    mu << b[0], 1e8 + 1e4 * b[1], 7.0, 2 * b[0] + 1, b[0] - 1e-4 * b[1];
    good.means.push_back(mu);
    Eigen::VectorXd s(5);
    s << 1, 1e4, 1, 2, 1;
    good.covariances.push_back(s.array().square().matrix().asDiagonal());
  }
  const EmResult rg = ExpectationMaximization().fit(data, good);
  expectFiniteSpd(rg);
  for (int j = 0; j < 3; ++j) {
    const auto js = static_cast<std::size_t>(j);
    EXPECT_NEAR(rg.mixture.means[js][0], tp.mu[js][0], 0.15);
    EXPECT_NEAR((rg.mixture.means[js][1] - 1e8) / 1e4, tp.mu[js][1], 0.15);
    EXPECT_NEAR(rg.mixture.means[js][2], 7.0, 1e-9);
  }
}

TEST(Degenerate, StateThatLosesAllObservations) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(500, 2);
  Mixture init = tp.start();
  init.means[2] = Eigen::Vector2d(1e4, -1e4);  // explains nothing
  init.covariances[2] = 1e-2 * Eigen::Matrix2d::Identity();
  const EmResult r = ExpectationMaximization().fit(EmData(x), init);
  expectFiniteSpd(r);
  EXPECT_GT(r.report.empty_state_updates, 0u);
  EXPECT_LT(r.mixture.weights[2], 1e-12);
  EXPECT_LT(r.responsibilities.col(2).maxCoeff(), 1e-12);
}

// A state of variance 2.3e4 along (0.88, 0.47) and 7e-20 across it (factorisable as given),
// the floor at 1e-12 (resolution_fraction 1e-6, data of unit scale): raising 7e-20 to 1e-12
// and rebuilding the matrix lost the 1e-12 in rounding (16 orders below 2.3e4), and the E-step
// used the Cholesky factor of the result, which had failed: the state took 6e-6 of the
// weight and moved to (-0.46, -0.46). Floored to 2.3e4 x 1e-12 across instead, it is a line
// none of the four observations is near (the nearest 0.4 away, 2600 standard deviations).
TEST(Degenerate, FlooredCovarianceStaysFactorisable) {
  Eigen::MatrixXd x(4, 2);
  x << 1, 1, 1, -1, -1, 1, -1, -1;  // centre 0, scale 1: standardised = feature units
  Mixture mix;
  mix.weights = Eigen::Vector2d(0.5, 0.5);
  mix.means = {Eigen::Vector2d(0, 0), Eigen::Vector2d(0.5, 0.5)};
  Eigen::Matrix2d r;
  r << 18001.697013102064, 9702.2335494896615, 9702.2335494896615, 5229.13677417914;
  mix.covariances = {r, Eigen::Matrix2d::Identity()};
  EmParams p;
  p.resolution_fraction = 1e-6;
  p.max_iterations = 1;
  const EmData data(x);
  ASSERT_EQ(data.scale(), Eigen::Vector2d(1, 1));
  const EmResult res = ExpectationMaximization(p).fit(data, mix);
  expectFiniteSpd(res);
  EXPECT_LT(res.mixture.weights[0], 1e-300);
  EXPECT_EQ(res.mixture.means[0], Eigen::Vector2d(0, 0));  // kept: no mass
  EXPECT_GE(res.report.empty_state_updates, 1u);
  EXPECT_LT(res.mixture.means[1].norm(), 1e-15);  // the other state takes all four
  EXPECT_LT((res.mixture.covariances[1] - Eigen::Matrix2d::Identity()).norm(), 1e-12);
}

TEST(Degenerate, InvalidInitialMixtureIsRepaired) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(300, 6);
  Mixture init = tp.start();
  init.covariances[0] << 1.0, 2.0, 2.0, 1.0;  // indefinite
  init.weights << -1.0, kNaN, 0.5;
  const EmResult r = ExpectationMaximization().fit(EmData(x), init);
  expectFiniteSpd(r);
  EXPECT_GE(r.report.invalid_initial_fixes, 3u);
}

TEST(Determinism, SameDataSameSeedBitForBit) {
  const ThreePlaces tp;
  const Eigen::MatrixXd x = tp.sample(2000, 17);
  const EmData d1(x), d2(x);
  const Mixture i1 = ExpectationMaximization::paperInitialisation(4, Eigen::Vector2d(-3, -3), Eigen::Vector2d(9, 9), d1, 42);
  const Mixture i2 = ExpectationMaximization::paperInitialisation(4, Eigen::Vector2d(-3, -3), Eigen::Vector2d(9, 9), d2, 42);
  const EmResult a = ExpectationMaximization().fit(d1, i1), b = ExpectationMaximization().fit(d2, i2);
  EXPECT_TRUE(bitEqual(a.responsibilities, b.responsibilities));
  EXPECT_TRUE(bitEqual(a.mixture.weights, b.mixture.weights));
  for (std::size_t j = 0; j < 4; ++j) {
    EXPECT_TRUE(bitEqual(a.mixture.means[j], b.mixture.means[j]));
    EXPECT_TRUE(bitEqual(a.mixture.covariances[j], b.mixture.covariances[j]));
  }
  // Paper initialisation: c = 1/N, mu inside the bounds, R = I in standardised units.
  for (std::size_t j = 0; j < 4; ++j) {
    EXPECT_DOUBLE_EQ(i1.weights[static_cast<Eigen::Index>(j)], 0.25);
    EXPECT_TRUE((i1.means[j].array() >= -3.0).all() && (i1.means[j].array() <= 9.0).all());
    EXPECT_TRUE(i1.covariances[j].isApprox(Eigen::MatrixXd(d1.scale().array().square().matrix().asDiagonal())));
  }
}

TEST(Entropy, PaperLiteralOnHandExample) {
  Eigen::MatrixXd w(3, 2);
  w << 1.0, 0.0, 0.5, 0.5, 0.2, 0.8;
  const Eigen::VectorXd h = paperEntropy(w);
  EXPECT_NEAR(h[0], 0.5 * std::log(0.5) + 0.2 * std::log(0.2), 1e-15);
  EXPECT_NEAR(h[1], 0.5 * std::log(0.5) + 0.8 * std::log(0.8), 1e-15);
  EXPECT_NEAR(h[0], -0.6684612, 1e-7);
  EXPECT_NEAR(h[1], -0.5250884, 1e-7);
  // (13) cannot say "too few": no observation and 1000 certain observations both give 0.
  Eigen::MatrixXd hard = Eigen::MatrixXd::Zero(1000, 2);
  hard.col(0).setOnes();
  EXPECT_EQ(paperEntropy(hard)[0], 0.0);
  EXPECT_EQ(paperEntropy(hard)[1], 0.0);
}

TEST(Entropy, NormalizedIsLogEffectiveCount) {
  Eigen::MatrixXd w(3, 2);
  w << 1.0, 0.0, 0.5, 0.5, 0.2, 0.8;
  const Eigen::VectorXd h = normalizedEntropy(w);
  const double q[3] = {1.0 / 1.7, 0.5 / 1.7, 0.2 / 1.7};
  double ref = 0.0;
  for (double v : q) ref -= v * std::log(v);
  EXPECT_NEAR(h[0], ref, 1e-14);
  Eigen::MatrixXd hard = Eigen::MatrixXd::Zero(1000, 2);
  hard.topRows(37).col(0).setOnes();
  hard.bottomRows(963).col(1).setOnes();
  EXPECT_NEAR(std::exp(normalizedEntropy(hard)[0]), 37.0, 1e-9);
  EXPECT_NEAR(std::exp(normalizedEntropy(hard)[1]), 963.0, 1e-9);
  EXPECT_EQ(normalizedEntropy(Eigen::MatrixXd::Zero(5, 1))[0], 0.0);
}

TEST(Mixture, ParameterCountAndValidate) {
  EXPECT_DOUBLE_EQ(mixtureParameterCount(3, 2), 3 * (1 + 2 + 3) - 1);
  EXPECT_DOUBLE_EQ(mixtureParameterCount(8, 4), 8 * (1 + 4 + 10) - 1);
  const ThreePlaces tp;
  Mixture m = tp.start();
  EXPECT_EQ(m.validate(), "");
  m.covariances[1] << 1, 2, 2, 1;
  EXPECT_NE(m.validate(), "");
}

// The E-step's exp: as accurate as std::exp over the whole log-responsibility range.
TEST(ExpNonPositive, MatchesStdExpToTwoUlp) {
  const int n = 200001;
  std::vector<double> x(n), y(n);
  for (int i = 0; i < n; ++i) x[static_cast<std::size_t>(i)] = -708.0 * i / (n - 1);
  x[1] = -1e-300;
  x[2] = -0.5 * std::log(2.0);  // the edges of the reduced range
  x[3] = -1.5 * std::log(2.0);
  expNonPositive(x.data(), y.data(), n);
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e = std::exp(x[static_cast<std::size_t>(i)]);
    worst = std::max(worst, std::abs(y[static_cast<std::size_t>(i)] - e) / e);
  }
  EXPECT_LT(worst, 4.5e-16);
  EXPECT_EQ(y[0], 1.0);
  EXPECT_GT(y[n - 1], 0.0);
  EXPECT_TRUE(std::isfinite(y[n - 1]));
}

// ---------------------------------------------------------------------------------------------
// Covariance structure (EmParams::covariance_type): the model size of issue 15.

namespace {

const CovarianceType kAllTypes[] = {CovarianceType::Full, CovarianceType::Diagonal, CovarianceType::Tied,
                                    CovarianceType::TiedDiagonal};

bool tiedType(CovarianceType t) { return t == CovarianceType::Tied || t == CovarianceType::TiedDiagonal; }
bool diagonalType(CovarianceType t) { return t == CovarianceType::Diagonal || t == CovarianceType::TiedDiagonal; }

// One EM iteration with missing features, written out per observation and state in feature
// units, independently of em.cpp (Ghahramani & Jordan 1994): the initial covariances projected
// onto the type (diagonal: their diagonals; tied: sum_j c_j R_j), the E-step from each state's
// marginal over the observed entries (inverse and determinant, no Cholesky), the M-step from
// the filled-in observations x^_ij = E[x | x_o, s_j] and the conditional covariances V_ij, then
// C_j = sum_i w_ij [(x^_ij - mu_j)(x^_ij - mu_j)^T + V_ij] and R_j = C_j / n_j (full),
// diag(C_j) / n_j (diagonal), sum_j C_j / t (tied), diag(sum_j C_j) / t (tied-diagonal).
Mixture bruteForceEmStep(const Eigen::MatrixXd& x, Mixture mix, CovarianceType type) {
  const int n = mix.numStates();
  const Eigen::Index t = x.rows(), m = x.cols();
  if (tiedType(type)) {
    Eigen::MatrixXd r = Eigen::MatrixXd::Zero(m, m);
    for (int j = 0; j < n; ++j) r += mix.weights[j] * mix.covariances[static_cast<std::size_t>(j)];
    for (Eigen::MatrixXd& c : mix.covariances) c = r;
  }
  if (diagonalType(type))
    for (Eigen::MatrixXd& c : mix.covariances) c = Eigen::MatrixXd(c.diagonal().asDiagonal());
  Eigen::MatrixXd w(t, n);
  std::vector<std::vector<Eigen::VectorXd>> xhat(static_cast<std::size_t>(t), std::vector<Eigen::VectorXd>(n));
  std::vector<std::vector<Eigen::MatrixXd>> v(static_cast<std::size_t>(t), std::vector<Eigen::MatrixXd>(n));
  for (Eigen::Index i = 0; i < t; ++i) {
    std::vector<int> o, mis;
    for (int k = 0; k < m; ++k) (std::isnan(x(i, k)) ? mis : o).push_back(k);
    const Eigen::VectorXd xo = x.row(i)(o).transpose();
    Eigen::VectorXd logw(n);
    for (int j = 0; j < n; ++j) {
      const Eigen::VectorXd& mu = mix.means[static_cast<std::size_t>(j)];
      const Eigen::MatrixXd& r = mix.covariances[static_cast<std::size_t>(j)];
      const Eigen::MatrixXd roo_inv = r(o, o).inverse();
      const Eigen::VectorXd d = xo - mu(o);
      logw[j] = std::log(mix.weights[j]) -
                0.5 * (static_cast<double>(o.size()) * std::log(2.0 * kPi) + std::log(r(o, o).determinant()) +
                       d.dot(roo_inv * d));
      Eigen::VectorXd filled = x.row(i).transpose();
      Eigen::MatrixXd cond = Eigen::MatrixXd::Zero(m, m);
      if (!mis.empty()) {
        const Eigen::MatrixXd reg = r(mis, o) * roo_inv;
        const Eigen::VectorXd fm = mu(mis) + reg * d;
        const Eigen::MatrixXd cm = r(mis, mis) - reg * r(o, mis);
        for (std::size_t a = 0; a < mis.size(); ++a) {
          filled[mis[a]] = fm[static_cast<Eigen::Index>(a)];
          for (std::size_t b = 0; b < mis.size(); ++b)
            cond(mis[a], mis[b]) = cm(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b));
        }
      }
      xhat[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = filled;
      v[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = cond;
    }
    w.row(i) = (logw.array() - logw.maxCoeff()).exp().transpose();
    w.row(i) /= w.row(i).sum();
  }
  Mixture out;
  out.weights = w.colwise().sum().transpose() / static_cast<double>(t);
  std::vector<Eigen::MatrixXd> c(static_cast<std::size_t>(n));
  Eigen::MatrixXd pooled = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j < n; ++j) {
    const double nj = w.col(j).sum();
    Eigen::VectorXd mu = Eigen::VectorXd::Zero(m);
    for (Eigen::Index i = 0; i < t; ++i) mu += w(i, j) * xhat[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
    mu /= nj;
    Eigen::MatrixXd cj = Eigen::MatrixXd::Zero(m, m);
    for (Eigen::Index i = 0; i < t; ++i) {
      const Eigen::VectorXd d = xhat[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] - mu;
      cj += w(i, j) * (d * d.transpose() + v[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)]);
    }
    out.means.push_back(mu);
    out.covariances.push_back(cj / nj);
    pooled += cj;
  }
  if (tiedType(type))
    for (Eigen::MatrixXd& r : out.covariances) r = pooled / static_cast<double>(t);
  if (diagonalType(type))
    for (Eigen::MatrixXd& r : out.covariances) r = Eigen::MatrixXd(r.diagonal().asDiagonal());
  return out;
}

// Two 3-D places with correlated features, 25 % of the entries missing (no row loses all).
Eigen::MatrixXd twoPlacesWithGaps(int t, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::bernoulli_distribution drop(0.25);
  Eigen::Matrix3d l0, l1;
  l0 << 1.0, 0, 0, 0.6, 0.8, 0, -0.3, 0.2, 0.5;
  l1 << 0.7, 0, 0, -0.4, 1.1, 0, 0.5, 0.5, 0.9;
  Eigen::MatrixXd x(t, 3);
  for (int i = 0; i < t; ++i) {
    const bool second = i % 5 >= 3;
    const Eigen::Vector3d z(g(rng), g(rng), g(rng));
    const Eigen::Vector3d v = second ? Eigen::Vector3d(Eigen::Vector3d(4, -1, 2) + l1 * z) : Eigen::Vector3d(l0 * z);
    x.row(i) = v.transpose();
    const int keep = static_cast<int>(rng() % 3);  // this entry always stays
    for (int k = 0; k < 3; ++k)
      if (k != keep && drop(rng)) x(i, k) = kNaN;
  }
  return x;
}

Mixture twoPlacesStart() {
  Mixture m;
  m.weights = Eigen::Vector2d(0.55, 0.45);
  m.means = {Eigen::Vector3d(0.5, 0.3, -0.2), Eigen::Vector3d(3.0, -0.5, 1.5)};
  Eigen::Matrix3d a, b;
  a << 1.2, 0.4, -0.2, 0.4, 0.9, 0.1, -0.2, 0.1, 0.6;
  b << 0.8, -0.3, 0.3, -0.3, 1.5, 0.4, 0.3, 0.4, 1.1;
  m.covariances = {a, b};
  return m;
}

}  // namespace

TEST(CovarianceType, NamesAndParameterCountsByHand) {
  const char* names[] = {"full", "diagonal", "tied", "tied_diagonal"};
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(toString(kAllTypes[k]), names[k]);
    CovarianceType t = CovarianceType::Full;
    ASSERT_TRUE(parseCovarianceType(names[k], &t));
    EXPECT_EQ(t, kAllTypes[k]);
  }
  CovarianceType t = CovarianceType::Tied;
  EXPECT_FALSE(parseCovarianceType("Full", &t));
  EXPECT_FALSE(parseCovarianceType("spherical", &t));
  EXPECT_FALSE(parseCovarianceType("", &t));
  EXPECT_EQ(t, CovarianceType::Tied);  // untouched
  EXPECT_EQ(EmParams().covariance_type, CovarianceType::Full);
  // N = 3 states, M = 8 features: full N(M + M(M+1)/2) + N - 1 = 3 (8 + 36) + 2 = 134;
  // diagonal N(2M) + N - 1 = 48 + 2 = 50; tied NM + M(M+1)/2 + N - 1 = 24 + 36 + 2 = 62;
  // tied-diagonal NM + M + N - 1 = 24 + 8 + 2 = 34.
  EXPECT_EQ(mixtureParameterCount(3, 8, CovarianceType::Full), 134.0);
  EXPECT_EQ(mixtureParameterCount(3, 8, CovarianceType::Diagonal), 50.0);
  EXPECT_EQ(mixtureParameterCount(3, 8, CovarianceType::Tied), 62.0);
  EXPECT_EQ(mixtureParameterCount(3, 8, CovarianceType::TiedDiagonal), 34.0);
  EXPECT_EQ(mixtureParameterCount(3, 8), 134.0);  // the default is full
  // One state: every type has M means and its covariance parameters, no weight.
  EXPECT_EQ(mixtureParameterCount(1, 4, CovarianceType::Full), 4.0 + 10.0);
  EXPECT_EQ(mixtureParameterCount(1, 4, CovarianceType::Tied), 4.0 + 10.0);
  EXPECT_EQ(mixtureParameterCount(1, 4, CovarianceType::Diagonal), 8.0);
  EXPECT_EQ(mixtureParameterCount(1, 4, CovarianceType::TiedDiagonal), 8.0);
  // 1-D: diagonal is full.
  EXPECT_EQ(mixtureParameterCount(5, 1, CovarianceType::Diagonal), mixtureParameterCount(5, 1, CovarianceType::Full));
}

// Data drawn from three Gaussians with diagonal covariances: the diagonal EM recovers means,
// variances and weights, and every covariance it returns is exactly diagonal.
TEST(CovarianceType, DiagonalEmRecoversThreeDiagonalGaussians) {
  const std::vector<Eigen::Vector3d> mu{{0, 0, 0}, {6, 1, -2}, {2, 7, 3}};
  const std::vector<Eigen::Vector3d> var{{1.0, 0.5, 2.0}, {0.4, 0.8, 0.3}, {0.6, 0.6, 1.5}};
  const Eigen::Vector3d weight(0.5, 0.3, 0.2);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u;
  Eigen::MatrixXd x(3000, 3);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const double r = u(rng);
    const std::size_t c = r < weight[0] ? 0 : (r < weight[0] + weight[1] ? 1 : 2);
    for (int k = 0; k < 3; ++k) x(i, k) = mu[c][k] + std::sqrt(var[c][k]) * g(rng);
  }
  Mixture start;
  start.weights = Eigen::Vector3d::Constant(1.0 / 3.0);
  start.means = {Eigen::Vector3d(1, -1, 1), Eigen::Vector3d(5, 2, -1), Eigen::Vector3d(3, 6, 2)};
  for (int j = 0; j < 3; ++j) start.covariances.push_back(Eigen::Matrix3d::Identity());
  EmParams p;
  p.covariance_type = CovarianceType::Diagonal;
  const EmResult r = ExpectationMaximization(p).fit(EmData(x), start);
  expectFiniteSpd(r);
  EXPECT_TRUE(r.report.converged);
  // Tolerances ~4 standard errors at the smallest place (~600 points): a mean's is
  // sqrt(var / 600) <= 0.06, so 0.25 on the 3-D distance; a variance's is var sqrt(2 / 600) =
  // 0.058 var, so 0.25 var; a weight's sqrt(0.2 0.8 / 3000) = 0.007, so 0.03.
  for (std::size_t j = 0; j < 3; ++j) {
    const Eigen::MatrixXd& c = r.mixture.covariances[j];
    EXPECT_LT((r.mixture.means[j] - mu[j]).norm(), 0.25) << "state " << j;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(c(k, k), var[j][k], 0.25 * var[j][k]) << "state " << j << " feature " << k;
      for (int l = 0; l < 3; ++l) {
        if (l != k) {
          EXPECT_EQ(c(k, l), 0.0) << "state " << j;
        }
      }
    }
    EXPECT_NEAR(r.mixture.weights[static_cast<Eigen::Index>(j)], weight[static_cast<Eigen::Index>(j)], 0.03);
  }
}

// Two places sharing one full covariance, seven hand-made points, separated by ~100 (so the
// memberships are 0 or 1 exactly): one tied M-step gives each place its own mean and the
// pooled scatter about those means over all seven points, as computed by hand:
//   A = (0,0), (2,1), (4,2), (2,3): mean (2, 1.5), scatter [[8, 4], [4, 5]];
//   B = (100,50), (101,50), (100,52): mean (301/3, 152/3), scatter [[2/3, -2/3], [-2/3, 8/3]];
//   R = (A + B) / 7 = [[26/21, 10/21], [10/21, 23/21]], c = (4/7, 3/7).
TEST(CovarianceType, TiedIsThePooledScatterByHand) {
  Eigen::MatrixXd x(7, 2);
  x << 0, 0, 2, 1, 100, 50, 4, 2, 101, 50, 2, 3, 100, 52;
  Mixture start;
  start.weights = Eigen::Vector2d(0.5, 0.5);
  start.means = {Eigen::Vector2d(1, 1), Eigen::Vector2d(99, 49)};
  start.covariances = {Eigen::Matrix2d::Identity(), 2.0 * Eigen::Matrix2d::Identity()};
  Eigen::Matrix2d pooled;
  pooled << 26.0 / 21.0, 10.0 / 21.0, 10.0 / 21.0, 23.0 / 21.0;
  for (CovarianceType type : {CovarianceType::Tied, CovarianceType::TiedDiagonal}) {
    EmParams p;
    p.covariance_type = type;
    p.max_iterations = 1;
    const EmResult one = ExpectationMaximization(p).fit(EmData(x), start);
    p.max_iterations = 50;  // hard memberships: the first M-step is already the fixed point
    const EmResult conv = ExpectationMaximization(p).fit(EmData(x), start);
    const Eigen::Matrix2d want = type == CovarianceType::Tied ? pooled : Eigen::Matrix2d(pooled.diagonal().asDiagonal());
    for (const EmResult* r : {&one, &conv}) {
      EXPECT_EQ(r->report.covariance_floors, 0u);
      EXPECT_NEAR(r->mixture.weights[0], 4.0 / 7.0, 1e-12);
      EXPECT_LT((r->mixture.means[0] - Eigen::Vector2d(2.0, 1.5)).norm(), 1e-9);
      EXPECT_LT((r->mixture.means[1] - Eigen::Vector2d(301.0 / 3.0, 152.0 / 3.0)).norm(), 1e-9);
      for (std::size_t j = 0; j < 2; ++j)
        EXPECT_LT((r->mixture.covariances[j] - want).cwiseAbs().maxCoeff(), 1e-9) << toString(type) << " state " << j;
      EXPECT_EQ(r->responsibilities(1, 0), 1.0);
      EXPECT_EQ(r->responsibilities(2, 0), 0.0);
    }
    // Shared: the two states' covariances are the same doubles.
    EXPECT_TRUE(bitEqual(conv.mixture.covariances[0], conv.mixture.covariances[1])) << toString(type);
  }
  // Full, on the same data: each place its own scatter / count ([[2, 1], [1, 1.25]] for A).
  EmParams p;
  p.max_iterations = 1;
  const EmResult full = ExpectationMaximization(p).fit(EmData(x), start);
  Eigen::Matrix2d a;
  a << 2.0, 1.0, 1.0, 1.25;
  EXPECT_LT((full.mixture.covariances[0] - a).cwiseAbs().maxCoeff(), 1e-9);
}

// The missing-feature EM stays exact for every type: one iteration of em.cpp (standardised
// units, block kernels, per-pattern conditional expectations) equals the update written out
// per observation and state in feature units, on 3-D data with 25 % of the entries missing.
TEST(CovarianceType, OneIterationWithMissingEntriesEqualsTheBruteForceUpdate) {
  const Eigen::MatrixXd x = twoPlacesWithGaps(80, 5);
  const EmData data(x);
  ASSERT_GT(data.incompleteRows(), 30u);
  ASSERT_EQ(data.droppedRows(), 0u);
  for (CovarianceType type : kAllTypes) {
    EmParams p;
    p.covariance_type = type;
    p.max_iterations = 1;
    p.resolution_fraction = kMinResolutionFraction;  // no floor: the plain update
    for (bool fast : {true, false}) {
      p.use_complete_fast_path = fast;
      const EmResult r = ExpectationMaximization(p).fit(data, twoPlacesStart());
      const Mixture want = bruteForceEmStep(x, twoPlacesStart(), type);
      ASSERT_EQ(r.report.iterations, 1);
      EXPECT_EQ(r.report.covariance_floors, 0u);
      for (std::size_t j = 0; j < 2; ++j) {
        EXPECT_NEAR(r.mixture.weights[static_cast<Eigen::Index>(j)], want.weights[static_cast<Eigen::Index>(j)], 1e-12);
        EXPECT_LT((r.mixture.means[j] - want.means[j]).cwiseAbs().maxCoeff(), 1e-11) << toString(type) << " " << j;
        EXPECT_LT((r.mixture.covariances[j] - want.covariances[j]).cwiseAbs().maxCoeff(), 1e-11)
            << toString(type) << " state " << j << "\n" << r.mixture.covariances[j] << "\nwant\n" << want.covariances[j];
      }
    }
  }
  // The types differ on these data (the test would not see a type ignored).
  const Mixture full = bruteForceEmStep(x, twoPlacesStart(), CovarianceType::Full);
  const Mixture tied = bruteForceEmStep(x, twoPlacesStart(), CovarianceType::Tied);
  const Mixture diagonal = bruteForceEmStep(x, twoPlacesStart(), CovarianceType::Diagonal);
  EXPECT_GT((full.covariances[0] - tied.covariances[0]).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_GT(std::abs(full.covariances[0](0, 1)), 0.05);
  EXPECT_GT((full.means[0] - diagonal.means[0]).cwiseAbs().maxCoeff(), 1e-3);  // the E-step differs too
}

// EM's log-likelihood L(S) never decreases, iteration after iteration, for each type, with
// missing entries (the constrained M-step maximises Q over the constrained set, so L(S) rises).
TEST(CovarianceType, LogLikelihoodNeverDecreases) {
  const ThreePlaces tp;
  Eigen::MatrixXd x = tp.sample(600, 17);
  std::mt19937_64 rng(4);
  std::bernoulli_distribution drop(0.2);
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    if (drop(rng)) x(i, static_cast<Eigen::Index>(rng() % 2)) = kNaN;
  const EmData data(x);
  for (CovarianceType type : kAllTypes) {
    EmParams p;
    p.covariance_type = type;
    p.delta_threshold = 0.0;  // run every iteration asked for
    p.max_iterations = 1;
    double previous = ExpectationMaximization(p).fit(data, tp.start()).report.log_likelihood;
    double first = previous;
    for (int k = 2; k <= 30; ++k) {
      p.max_iterations = k;
      const double ll = ExpectationMaximization(p).fit(data, tp.start()).report.log_likelihood;
      EXPECT_GE(ll, previous - 1e-9 * std::abs(previous)) << toString(type) << " iteration " << k;
      previous = ll;
    }
    EXPECT_GT(previous, first + 1.0) << toString(type);  // and it did climb
  }
}

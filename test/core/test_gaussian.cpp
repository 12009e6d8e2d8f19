#include <cmath>

#include <gtest/gtest.h>

#include "topo_em/core/gaussian.h"

namespace topo_em {
namespace core {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(Gaussian, UnivariateMatchesClosedForm) {
  // N(x; 1, 4) at x = 3: -0.5*log(2*pi*4) - (3-1)^2/(2*4) = -1.612085713764618 - 0.5
  Gaussian g(Eigen::VectorXd::Constant(1, 1.0), Eigen::MatrixXd::Constant(1, 1, 4.0));
  ASSERT_TRUE(g.ok());
  EXPECT_NEAR(g.logPdf(Eigen::VectorXd::Constant(1, 3.0)), -2.112085713764618, 1e-12);
  EXPECT_NEAR(g.logDeterminant(), std::log(4.0), 1e-15);
}

TEST(Gaussian, BivariateCorrelated) {
  Eigen::Vector2d mu(1.0, -1.0);
  Eigen::Matrix2d r;
  r << 2.0, 1.0, 1.0, 2.0;  // |R| = 3, R^-1 = [2 -1; -1 2] / 3
  Gaussian g(mu, r);
  // o - mu = (1, 1): Mahalanobis^2 = (2 - 1 - 1 + 2) / 3 = 2/3
  const Eigen::Vector2d o(2.0, 0.0);
  EXPECT_NEAR(g.mahalanobis2(o), 2.0 / 3.0, 1e-14);
  EXPECT_NEAR(g.logPdf(o), -std::log(2.0 * M_PI) - 0.5 * std::log(3.0) - 1.0 / 3.0, 1e-13);
}

TEST(Gaussian, MissingDimensionIsMarginalisedOut) {
  Eigen::Vector2d mu(1.0, -1.0);
  Eigen::Matrix2d r;
  r << 2.0, 1.0, 1.0, 2.0;
  Gaussian g(mu, r);
  // Marginal of the first feature is N(1, 2): at 2, -0.5 log(4 pi) - 1/4.
  EXPECT_NEAR(g.logPdf(Eigen::Vector2d(2.0, kNaN)), -0.5 * std::log(4.0 * M_PI) - 0.25, 1e-13);
  // Nothing observed: density 1.
  EXPECT_EQ(g.logPdf(Eigen::Vector2d(kNaN, kNaN)), 0.0);
  EXPECT_EQ(countObserved(Eigen::Vector2d(kNaN, 3.0)), 1);
}

TEST(Gaussian, RejectsNonPositiveDefinite) {
  Eigen::Matrix2d r;
  r << 1.0, 2.0, 2.0, 1.0;  // eigenvalues 3 and -1
  EXPECT_FALSE(Gaussian(Eigen::Vector2d::Zero(), r).ok());
  EXPECT_FALSE(Gaussian(Eigen::Vector2d::Zero(), Eigen::Matrix3d::Identity()).ok());
}

TEST(LogSumExp, StableForLargeMagnitudes) {
  Eigen::Vector3d x(-1000.0, -1000.0, -1000.0 - std::log(2.0));
  EXPECT_NEAR(logSumExp(x), -1000.0 + std::log(2.5), 1e-12);
  Eigen::Vector2d y(800.0, 800.0);
  EXPECT_NEAR(logSumExp(y), 800.0 + std::log(2.0), 1e-12);
  EXPECT_TRUE(std::isinf(logSumExp(Eigen::VectorXd(0))));
}

}  // namespace
}  // namespace core
}  // namespace topo_em

// MarginalWhitener: L_o^-1 (x_o - mu_o) over the observed features, by hand.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "topo_em/core/marginal_whitener.h"

namespace topo_em {
namespace core {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Two states over 3 features. State 0: mean (1, 2, 3), covariance with var 4, 9, 16 and
// cov(x0, x2) = 4. State 1: a covariance singular over {0, 2} (x2 = x0), regular over {0, 1}.
Mixture twoStates() {
  Mixture m;
  m.weights = Eigen::Vector2d(0.5, 0.5);
  m.means = {Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(0.0, 0.0, 0.0)};
  Eigen::Matrix3d r0;
  r0 << 4, 0, 4,  //
      0, 9, 0,    //
      4, 0, 16;
  Eigen::Matrix3d r1;
  r1 << 1, 0, 1,  //
      0, 1, 0,    //
      1, 0, 1;
  m.covariances = {r0, r1};
  return m;
}

TEST(MarginalWhitener, WhitensOverTheObservedFeaturesAsByHand) {
  const Mixture mix = twoStates();
  MarginalWhitener w(mix);
  // Row (3, -, 7): o = {0, 2}, offset (2, 4), R_oo = [[4, 4], [4, 16]], L = [[2, 0], [2, sqrt 12]]:
  // y0 = 2 / 2 = 1, y1 = (4 - 2 y0) / sqrt 12 = 1 / sqrt 3; |y|^2 = 4/3 = d' R_oo^-1 d.
  ASSERT_TRUE(w.setRow(Eigen::RowVector3d(3.0, kNaN, 7.0)));
  EXPECT_EQ(w.observed(), (std::vector<int>{0, 2}));
  const Eigen::VectorXd* y = w.whiten(0);
  ASSERT_NE(y, nullptr);
  ASSERT_EQ(y->size(), 2);
  EXPECT_NEAR((*y)[0], 1.0, 1e-15);
  EXPECT_NEAR((*y)[1], 1.0 / std::sqrt(3.0), 1e-15);
  EXPECT_NEAR(y->squaredNorm(), 4.0 / 3.0, 1e-15);
  // State 1 over {0, 2} is singular: no whitened offset.
  EXPECT_EQ(w.whiten(1), nullptr);

  // Another set, {0, 1}: diagonal there, y = ((3 - 1) / 2, (5 - 2) / 3); state 1 regular: (3, 5).
  ASSERT_TRUE(w.setRow(Eigen::RowVector3d(3.0, 5.0, kNaN)));
  EXPECT_EQ(w.observed(), (std::vector<int>{0, 1}));
  y = w.whiten(0);
  ASSERT_NE(y, nullptr);
  EXPECT_NEAR((*y)[0], 1.0, 1e-15);
  EXPECT_NEAR((*y)[1], 1.0, 1e-15);
  y = w.whiten(1);
  ASSERT_NE(y, nullptr);
  EXPECT_DOUBLE_EQ((*y)[0], 3.0);
  EXPECT_DOUBLE_EQ((*y)[1], 5.0);

  // Back to the first set, other values (its kept factor, its scratch): (1, -, 3) is the mean.
  ASSERT_TRUE(w.setRow(Eigen::RowVector3d(1.0, kNaN, 3.0)));
  y = w.whiten(0);
  ASSERT_NE(y, nullptr);
  EXPECT_EQ(y->size(), 2);
  EXPECT_EQ(y->squaredNorm(), 0.0);
}

TEST(MarginalWhitener, RowsWithoutFiniteFeaturesAndStridedRows) {
  const Mixture mix = twoStates();
  MarginalWhitener w(mix);
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(w.setRow(Eigen::RowVector3d(kNaN, inf, kNaN)));  // neither NaN nor inf counts as observed
  EXPECT_TRUE(w.observed().empty());
  // A row of a column-major store (stride 2 between features) reads as the row itself.
  Eigen::MatrixXd store(2, 3);
  store << 9.0, 9.0, 9.0,  //
      3.0, 2.0, 7.0;
  ASSERT_TRUE(w.setRow(store.row(1)));
  EXPECT_EQ(w.observed(), (std::vector<int>{0, 1, 2}));
  const Eigen::VectorXd* y = w.whiten(0);
  ASSERT_NE(y, nullptr);
  // Full set: L = [[2, 0, 0], [0, 3, 0], [2, 0, sqrt 12]], offset (2, 0, 4): y = (1, 0, 1 / sqrt 3).
  EXPECT_NEAR((*y)[0], 1.0, 1e-15);
  EXPECT_NEAR((*y)[1], 0.0, 1e-15);
  EXPECT_NEAR((*y)[2], 1.0 / std::sqrt(3.0), 1e-15);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

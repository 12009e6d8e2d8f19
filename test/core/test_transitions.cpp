#include "topo_em/core/transitions.h"

#include <limits>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace topo_em {
namespace core {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// One-hot responsibilities for a sequence of state indices.
Eigen::MatrixXd oneHot(const std::vector<int>& states, int n) {
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(states.size()), n);
  for (std::size_t t = 0; t < states.size(); ++t) w(static_cast<Eigen::Index>(t), states[t]) = 1.0;
  return w;
}

TransitionEstimator estimator(double alpha) {
  TransitionParams p;
  p.dirichlet_alpha = alpha;
  return TransitionEstimator(p);
}

TEST(TransitionParams, Validate) {
  EXPECT_EQ(TransitionParams().validate(), "");
  for (double bad : {0.0, -1.0, kNaN, std::numeric_limits<double>::infinity()}) {
    TransitionParams p;
    p.dirichlet_alpha = bad;
    EXPECT_NE(p.validate(), "") << bad;
    EXPECT_THROW(TransitionEstimator{p}, std::invalid_argument);
  }
}

// w = [1 0; .5 .5; 0 1]:
//   pair (0,1): [1 0]^T [.5 .5] = [.5 .5; 0 0]
//   pair (1,2): [.5 .5]^T [0 1] = [0 .5; 0 .5]
//   xi = [.5 1; 0 .5];  alpha = 0.1: A = [.6 1.1]/1.7, [.1 .6]/.7
TEST(TransitionEstimator, HandComputedSoftCounts) {
  Eigen::MatrixXd w(3, 2);
  w << 1.0, 0.0, 0.5, 0.5, 0.0, 1.0;
  const TransitionEstimate e = estimator(0.1).estimate(w);
  Eigen::MatrixXd counts(2, 2);
  counts << 0.5, 1.0, 0.0, 0.5;
  EXPECT_LT((e.counts - counts).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_NEAR(e.transitions(0, 0), 0.6 / 1.7, 1e-15);
  EXPECT_NEAR(e.transitions(0, 1), 1.1 / 1.7, 1e-15);
  EXPECT_NEAR(e.transitions(1, 0), 0.1 / 0.7, 1e-15);
  EXPECT_NEAR(e.transitions(1, 1), 0.6 / 0.7, 1e-15);
  EXPECT_EQ(e.pairs_used, 2u);
  EXPECT_EQ(e.pairs_at_breaks, 0u);
  EXPECT_EQ(e.rows_rejected, 0u);

  // Rows are normalised before use: scaling a row changes nothing.
  Eigen::MatrixXd scaled = w;
  scaled.row(1) *= 4.0;
  scaled.row(2) *= 0.25;
  EXPECT_LT((estimator(0.1).estimate(scaled).transitions - e.transitions).cwiseAbs().maxCoeff(), 1e-15);
}

// corridor (0) x20 -> entrance (1) x5 -> room (2) x20 -> entrance x5 -> corridor x20.
std::vector<int> corridorEntranceRoom() {
  std::vector<int> s;
  for (int k : {0, 1, 2, 1, 0}) s.insert(s.end(), k == 1 ? 5 : 20, k);
  return s;
}

TEST(TransitionEstimator, CorridorReachesRoomOnlyThroughEntrance) {
  const std::vector<int> seq = corridorEntranceRoom();
  const double alpha = 0.01;
  const TransitionEstimate e = estimator(alpha).estimate(oneHot(seq, 3));
  // Hand count of the 69 pairs: C->C 19+19, C->E 1, E->C 1, E->E 4+4, E->R 1, R->E 1, R->R 19.
  Eigen::MatrixXd h(3, 3);
  h << 38, 1, 0,
       1, 8, 1,
       0, 1, 19;
  EXPECT_LT((e.counts - h).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(e.pairs_used, 69u);
  EXPECT_NEAR(e.transitions(0, 2), alpha / (39 + 3 * alpha), 1e-15);  // corridor -> room ~ 0
  EXPECT_NEAR(e.transitions(2, 0), alpha / (20 + 3 * alpha), 1e-15);
  EXPECT_NEAR(e.transitions(0, 1), (1 + alpha) / (39 + 3 * alpha), 1e-15);
  EXPECT_NEAR(e.transitions(1, 2), (1 + alpha) / (10 + 3 * alpha), 1e-15);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(e.transitions.row(i).sum(), 1.0, 1e-15);
}

// Soft responsibilities a on the true state, b on each other one: w_t = F^T e_{s_t} with
// F = b 11^T + (a - b) I (symmetric), so xi = sum_t F e_{s_{t-1}} e_{s_t}^T F = F H F with H the
// hard counts above.
TEST(TransitionEstimator, SoftResponsibilitiesGiveTheSmearedHardCounts) {
  const double a = 0.998, b = 0.001;
  const std::vector<int> seq = corridorEntranceRoom();
  const Eigen::MatrixXd f = Eigen::MatrixXd::Constant(3, 3, b) + (a - b) * Eigen::MatrixXd::Identity(3, 3);
  const Eigen::MatrixXd w = oneHot(seq, 3) * f;
  Eigen::MatrixXd h(3, 3);
  h << 38, 1, 0,
       1, 8, 1,
       0, 1, 19;
  const TransitionEstimate e = estimator(0.01).estimate(w);
  EXPECT_LT((e.counts - f * h * f).cwiseAbs().maxCoeff(), 1e-12);
  // xi(C,R) = sum_kl F_Ck H_kl F_lR = 38 a b + 19 b a + ... = 0.059 of a row total 38.95 (A = 0.0015),
  // against xi(C,E) = a a + 38 a b + 8 b a + ... = 1.043 (A = 0.027)
  EXPECT_LT(e.transitions(0, 2), 0.002);
  EXPECT_GT(e.transitions(0, 1), 0.025);
}

TEST(TransitionEstimator, SegmentBreaksCutPairs) {
  // A A B | C B with the break at row 3: B->C is not a transition.
  const Eigen::MatrixXd w = oneHot({0, 0, 1, 2, 1}, 3);
  const TransitionEstimate e = estimator(0.01).estimate(w, {3, 0, 5, 99, 3});
  EXPECT_EQ(e.pairs_used, 3u);
  EXPECT_EQ(e.pairs_at_breaks, 1u);
  EXPECT_EQ(e.breaks_ignored, 4u);  // 0, 5 (= T), 99, and the repeated 3
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(3, 3);
  h(0, 0) = 1;
  h(0, 1) = 1;
  h(2, 1) = 1;
  EXPECT_EQ(e.counts, h);
  const TransitionEstimate without = estimator(0.01).estimate(w);
  EXPECT_EQ(without.counts(1, 2), 1.0);
}

TEST(TransitionEstimator, BadRowsAreRejectedWithBothTheirPairs) {
  Eigen::MatrixXd w = oneHot({0, 0, 1, 1, 1, 0, 0}, 2);
  w(1, 0) = kNaN;   // kills pairs (0,1) and (1,2)
  w(4, 1) = -0.5;   // negative: kills (3,4) and (4,5)
  w.row(6).setZero();  // no mass: kills (5,6)
  const TransitionEstimate e = estimator(0.5).estimate(w);
  EXPECT_EQ(e.rows_rejected, 3u);
  EXPECT_EQ(e.pairs_used, 1u);  // only (2,3): 1 -> 1
  EXPECT_EQ(e.counts(1, 1), 1.0);
  EXPECT_EQ(e.counts.sum(), 1.0);
  EXPECT_TRUE(e.transitions.allFinite());
  EXPECT_NEAR(e.transitions(0, 0), 0.5, 1e-15);  // never left: prior only, uniform
  EXPECT_NEAR(e.transitions(1, 1), 1.5 / 2.0, 1e-15);
}

TEST(TransitionEstimator, DegenerateSizes) {
  const TransitionEstimate none = estimator(0.01).estimate(Eigen::MatrixXd(0, 3));
  ASSERT_EQ(none.transitions.rows(), 3);
  EXPECT_LT((none.transitions.array() - 1.0 / 3.0).abs().maxCoeff(), 1e-15);
  EXPECT_EQ(none.pairs_used, 0u);
  const TransitionEstimate one = estimator(0.01).estimate(oneHot({2}, 3));
  EXPECT_LT((one.transitions.array() - 1.0 / 3.0).abs().maxCoeff(), 1e-15);
  const TransitionEstimate empty = estimator(0.01).estimate(Eigen::MatrixXd(5, 0));
  EXPECT_EQ(empty.transitions.size(), 0);
  EXPECT_EQ(empty.rows_rejected, 5u);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

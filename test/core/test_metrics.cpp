// Clustering scores against hand-computed values and scikit-learn 1.2's outputs for the same
// inputs (sklearn.metrics.adjusted_rand_score / normalized_mutual_info_score, printed with
// repr(); the hand derivations are in the comments).
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/tools/metrics.h"

using topo_em::tools::adjustedRandIndex;
using topo_em::tools::contingencyTable;
using topo_em::tools::normalizedMutualInformation;
using topo_em::tools::purity;

namespace {

constexpr double kTol = 1e-12;

TEST(Metrics, AdjustedRandIndexMatchesScikitLearn) {
  // adjusted_rand_score([0,0,1,1],[0,0,1,2]) = 0.5714285714285714: table (2,0),(0,1),(0,1);
  // sum_ij C(n_ij,2) = 1, rows 1, columns 2, C(4,2) = 6: expected 1*2/6 = 1/3, max 1.5,
  // (1 - 1/3) / (1.5 - 1/3) = 4/7.
  EXPECT_NEAR(adjustedRandIndex({0, 0, 1, 2}, {0, 0, 1, 1}), 4.0 / 7.0, kTol);
  EXPECT_NEAR(adjustedRandIndex({0, 0, 1, 1}, {0, 0, 1, 2}), 0.5714285714285714, kTol);  // symmetric
  // Rows (2,1,0),(0,1,2): index 2, expected 6*3/15 = 1.2, max 4.5 -> 0.8 / 3.3.
  EXPECT_NEAR(adjustedRandIndex({0, 0, 1, 1, 2, 2}, {0, 0, 0, 1, 1, 1}), 0.8 / 3.3, kTol);
  EXPECT_NEAR(adjustedRandIndex({0, 0, 0, 1, 1, 1}, {0, 1, 2, 0, 1, 2}), -0.36363636363636365, kTol);
  EXPECT_NEAR(adjustedRandIndex({1, 1, 1, 0, 0, 0, 2, 2, 0}, {0, 0, 1, 1, 1, 2, 2, 2, 2}), 0.16923076923076924, kTol);
}

TEST(Metrics, AdjustedRandIndexEdgeCasesFollowScikitLearn) {
  EXPECT_DOUBLE_EQ(adjustedRandIndex({1, 1, 0, 0}, {0, 0, 1, 1}), 1.0);       // renamed partition
  EXPECT_DOUBLE_EQ(adjustedRandIndex({0, 1, 2, 3}, {0, 0, 0, 0}), 0.0);       // all singletons vs one class
  EXPECT_DOUBLE_EQ(adjustedRandIndex({5, 5, 5, 5}, {0, 0, 0, 0}), 1.0);       // both trivial
  EXPECT_DOUBLE_EQ(adjustedRandIndex({0, 1, 2, 3}, {7, 8, 9, 4}), 1.0);       // both all singletons
  EXPECT_DOUBLE_EQ(adjustedRandIndex(std::vector<int>{}, std::vector<int>{}), 1.0);
  EXPECT_DOUBLE_EQ(adjustedRandIndex({3}, {0}), 1.0);
}

TEST(Metrics, NormalizedMutualInformationMatchesScikitLearn) {
  // The clustering refines the classes: I = H(classes) = ln 2, H(clusters) = 1.5 ln 2,
  // arithmetic normalisation: ln 2 / (1.25 ln 2) = 0.8.
  EXPECT_NEAR(normalizedMutualInformation({0, 0, 1, 2}, {0, 0, 1, 1}), 0.8, kTol);
  // I = (2/3) ln 2, H = ln 2 and ln 3: (4/3) ln 2 / ln 6.
  EXPECT_NEAR(normalizedMutualInformation({0, 0, 1, 1, 2, 2}, {0, 0, 0, 1, 1, 1}), 4.0 / 3.0 * std::log(2.0) / std::log(6.0),
              kTol);
  EXPECT_NEAR(normalizedMutualInformation({0, 0, 1, 1, 2, 2}, {0, 0, 0, 1, 1, 1}), 0.5158037429793888, kTol);
  EXPECT_NEAR(normalizedMutualInformation({1, 1, 1, 0, 0, 0, 2, 2, 0}, {0, 0, 1, 1, 1, 2, 2, 2, 2}), 0.5096070168485125,
              kTol);
  EXPECT_DOUBLE_EQ(normalizedMutualInformation({0, 0, 0, 1, 1, 1}, {0, 1, 2, 0, 1, 2}), 0.0);  // independent
  EXPECT_DOUBLE_EQ(normalizedMutualInformation({0, 1, 2, 3}, {0, 0, 0, 0}), 0.0);
  EXPECT_DOUBLE_EQ(normalizedMutualInformation({4, 4, 4, 4}, {1, 1, 1, 1}), 1.0);
  EXPECT_DOUBLE_EQ(normalizedMutualInformation({1, 1, 0, 0}, {0, 0, 1, 1}), 1.0);
}

TEST(Metrics, PurityAndMajorityMapping) {
  // Clusters {0: a a b}, {1: b b}, {2: c a}: majorities 2 + 2 + 1 (tie a/c -> smallest code a) = 5 of 7.
  const std::vector<int> clusters{0, 0, 0, 1, 1, 2, 2};
  const std::vector<int> classes{0, 0, 1, 1, 1, 2, 0};
  const auto table = contingencyTable(clusters, classes);
  EXPECT_NEAR(purity(table), 5.0 / 7.0, kTol);
  const auto mapping = topo_em::tools::majorityMapping(table);
  ASSERT_EQ(mapping.size(), 3u);
  EXPECT_EQ(mapping.at(0), 0);
  EXPECT_EQ(mapping.at(1), 1);
  EXPECT_EQ(mapping.at(2), 0);
  EXPECT_NEAR(topo_em::tools::mappedAccuracy(mapping, clusters, classes), purity(table), kTol);
  // A mapping applied to other samples: cluster 9 is unknown and counts as wrong.
  EXPECT_NEAR(topo_em::tools::mappedAccuracy(mapping, {0, 1, 9, 2}, {0, 0, 2, 0}), 0.5, kTol);
  // Over-segmentation is not penalised by purity, it is by ARI.
  EXPECT_DOUBLE_EQ(purity({0, 1, 2, 3}, {0, 0, 1, 1}), 1.0);
  EXPECT_LT(adjustedRandIndex({0, 1, 2, 3}, {0, 0, 1, 1}), 0.01);
}

TEST(Metrics, ContingencyTableAndScores) {
  const auto table = contingencyTable({7, 7, 3, 3, 3}, {1, 0, 0, 0, 2});
  ASSERT_EQ(table.clusters, (std::vector<int>{3, 7}));
  ASSERT_EQ(table.classes, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(table.counts[0], (std::vector<std::size_t>{2, 0, 1}));
  EXPECT_EQ(table.counts[1], (std::vector<std::size_t>{1, 1, 0}));
  EXPECT_EQ(table.total, 5u);
  const auto s = topo_em::tools::scoreClustering(table);
  EXPECT_EQ(s.samples, 5u);
  EXPECT_EQ(s.clusters, 2u);
  EXPECT_EQ(s.classes, 3u);
  EXPECT_NEAR(s.purity, 3.0 / 5.0, kTol);
  const std::string text = topo_em::tools::formatContingencyTable(table, {}, {"corridor", "doorway", "room"});
  EXPECT_NE(text.find("corridor"), std::string::npos);
  EXPECT_NE(text.find("total"), std::string::npos);
  EXPECT_EQ(text,
            "state \\ label  corridor  doorway  room  total\n"
            "3                     2        0     1      3\n"
            "7                     1        1     0      2\n"
            "total                 3        1     1      5\n");
  EXPECT_THROW(contingencyTable({0, 1}, {0}), std::invalid_argument);
}

TEST(Metrics, EncodeLabelsIsSortedAndStable) {
  const auto e = topo_em::tools::encodeLabels({"room", "corridor", "room", "doorway"});
  EXPECT_EQ(e.names, (std::vector<std::string>{"corridor", "doorway", "room"}));
  EXPECT_EQ(e.codes, (std::vector<int>{2, 0, 2, 1}));
}

}  // namespace

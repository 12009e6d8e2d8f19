// Graph edges (graph_edges.h) on hand-made soft transition counts.
#include "topo_em/core/graph_edges.h"

#include <limits>

#include <gtest/gtest.h>

using namespace topo_em::core;

namespace {

bool hasEdge(const std::vector<GraphEdge>& edges, int from, int to) {
  for (const GraphEdge& e : edges)
    if (e.from == from && e.to == to) return true;
  return false;
}

}  // namespace

TEST(GraphEdges, ParamsValidate) {
  EXPECT_EQ(GraphEdgeParams().validate(), "");
  GraphEdgeParams p;
  p.min_share = 0.0;
  EXPECT_NE(p.validate().find("min_share"), std::string::npos);
  p = GraphEdgeParams();
  p.min_count = -1.0;
  EXPECT_NE(p.validate().find("min_count"), std::string::npos);
}

TEST(GraphEdges, AChainWithStaysNearOneShowsItsTwoEdges) {
  // The paper's world: corridor (0) -> entrance (1) -> room (2), driven once, then round the
  // room. Stays are 0.999 / 0.87 / 0.98; a trickle of 0.03 between corridor and room from
  // overlapping Gaussians. Every off-diagonal probability of the corridor is ~0.001.
  Eigen::MatrixXd c(3, 3);
  c << 946.0, 1.04, 0.03,
       0.02, 270.0, 42.0,
       0.03, 40.0, 1698.0;
  const std::vector<GraphEdge> e = graphEdges(c);
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0].from, 0);
  EXPECT_EQ(e[0].to, 1);
  EXPECT_DOUBLE_EQ(e[0].count, 1.04);
  EXPECT_NEAR(e[0].share, 1.04 / 1.07, 1e-15);
  EXPECT_TRUE(hasEdge(e, 1, 2));
  EXPECT_NEAR(e[1].share, 42.0 / 42.02, 1e-15);
  EXPECT_TRUE(hasEdge(e, 2, 1));
  EXPECT_FALSE(hasEdge(e, 0, 2));
  EXPECT_FALSE(hasEdge(e, 2, 0));
  EXPECT_FALSE(hasEdge(e, 1, 0));
}

TEST(GraphEdges, ShareAndCountBothBound) {
  // Row 0 leaves 10 times: 6 to 1 (0.6), 3 to 2 (0.3), 1 to 3 (0.1 < 0.2).
  // Row 1 leaves 0.4 times in all, all to 0: share 1 but count 0.4 < 0.5.
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(4, 4);
  c(0, 0) = 100;
  c(0, 1) = 6;
  c(0, 2) = 3;
  c(0, 3) = 1;
  c(1, 1) = 50;
  c(1, 0) = 0.4;
  const std::vector<GraphEdge> e = graphEdges(c);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_TRUE(hasEdge(e, 0, 1));
  EXPECT_TRUE(hasEdge(e, 0, 2));
  EXPECT_NEAR(e[1].share, 0.3, 1e-15);
  GraphEdgeParams loose;
  loose.min_share = 0.1;
  loose.min_count = 0.0;
  EXPECT_EQ(graphEdges(c, loose).size(), 4u);  // 0->1, 0->2, 0->3 (exactly 0.1), 1->0
}

TEST(GraphEdges, AStateNeverLeftHasNoEdges) {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(2, 2);
  c(0, 0) = 500;
  c(1, 1) = 3;
  EXPECT_TRUE(graphEdges(c).empty());
}

TEST(GraphEdges, BadInputGivesNoEdges) {
  EXPECT_TRUE(graphEdges(Eigen::MatrixXd(2, 3)).empty());
  Eigen::MatrixXd c = Eigen::MatrixXd::Ones(2, 2);
  c(0, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(graphEdges(c).empty());
  c(0, 1) = -1.0;
  EXPECT_TRUE(graphEdges(c).empty());
  EXPECT_TRUE(graphEdges(Eigen::MatrixXd()).empty());
  GraphEdgeParams bad;
  bad.min_share = 2.0;
  EXPECT_TRUE(graphEdges(Eigen::MatrixXd::Ones(2, 2), bad).empty());
}

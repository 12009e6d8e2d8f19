#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/rviz/node_placement.h"

namespace topo_em {
namespace rviz_plugins {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

void expectPoint(const Point3& p, double x, double y, double z, double tol = 1e-12) {
  EXPECT_NEAR(p.x, x, tol);
  EXPECT_NEAR(p.y, y, tol);
  EXPECT_NEAR(p.z, z, tol);
}

TEST(NodePlacement, CentroidPerState) {
  NodePlacement np;
  EXPECT_TRUE(np.addPose(5, {0.0, 0.0, 0.0}));
  EXPECT_TRUE(np.addPose(5, {2.0, 0.0, 0.0}));
  EXPECT_TRUE(np.addPose(5, {1.0, 3.0, 0.3}));
  EXPECT_TRUE(np.addPose(8, {-4.0, 1.0, 0.0}));
  Point3 c;
  ASSERT_TRUE(np.centroid(5, &c));
  expectPoint(c, 1.0, 1.0, 0.1);
  ASSERT_TRUE(np.centroid(8, &c));
  expectPoint(c, -4.0, 1.0, 0.0);
  EXPECT_EQ(np.poseCount(5), 3u);
  EXPECT_EQ(np.poseCount(8), 1u);
  EXPECT_EQ(np.placedCount(), 2u);
  EXPECT_FALSE(np.centroid(6, &c));
  EXPECT_EQ(np.poseCount(6), 0u);
}

TEST(NodePlacement, NonFinitePoseRefused) {
  NodePlacement np;
  np.addPose(1, {1.0, 1.0, 0.0});
  EXPECT_FALSE(np.addPose(1, {kNaN, 0.0, 0.0}));
  EXPECT_FALSE(np.addPose(1, {0.0, std::numeric_limits<double>::infinity(), 0.0}));
  EXPECT_FALSE(np.addPose(2, {0.0, 0.0, kNaN}));
  Point3 c;
  ASSERT_TRUE(np.centroid(1, &c));
  expectPoint(c, 1.0, 1.0, 0.0);
  EXPECT_EQ(np.poseCount(1), 1u);
  EXPECT_FALSE(np.centroid(2, &c)) << "a refused pose must not create a node";
}

TEST(NodePlacement, FarFromOriginKeepsPrecision) {
  // 10^5 poses alternating 1e6 +- 0.5: the centroid is 1e6 exactly up to rounding.
  NodePlacement np;
  for (int k = 0; k < 100000; ++k) np.addPose(0, {1e6 + (k % 2 ? 0.5 : -0.5), 0.0, 0.0});
  Point3 c;
  ASSERT_TRUE(np.centroid(0, &c));
  EXPECT_NEAR(c.x, 1e6, 1e-6);
}

TEST(NodePlacement, ClearForgetsEveryState) {
  NodePlacement np;
  np.addPose(1, {0.0, 0.0, 0.0});
  np.addPose(3, {2.0, 0.0, 0.0});
  EXPECT_EQ(np.placedCount(), 2u);
  np.clear();
  EXPECT_EQ(np.placedCount(), 0u);
  Point3 c;
  EXPECT_FALSE(np.centroid(1, &c));
  EXPECT_EQ(np.poseCount(3), 0u);
}

TEST(PlaceNodes, StatesWithoutPosesSitBesideTheirStrongestNeighbour) {
  NodePlacement np;
  np.addPose(10, {0.0, 0.0, 0.0});
  np.addPose(20, {4.0, 0.0, 1.0});
  // 30: strongest with 20 (5 + 0) over 10 (1); 60: with 20 (3); 40: only with 30 (2); 50: none.
  const std::vector<std::uint32_t> ids = {10, 20, 30, 40, 50, 60};
  std::vector<double> s(36, 0.0);
  auto set = [&](std::size_t i, std::size_t j, double v) { s[i * 6 + j] = v; };
  set(0, 0, 100);
  set(1, 1, 100);
  set(2, 1, 5);
  set(2, 0, 1);
  set(5, 1, 1);
  set(1, 5, 2);
  set(3, 2, 2);
  const std::vector<NodeSpot> spots = placeNodes(ids, s, np, 2.0);
  ASSERT_EQ(spots.size(), 6u);
  EXPECT_TRUE(spots[0].has_poses);
  expectPoint(spots[1].position, 4.0, 0.0, 1.0);
  EXPECT_FALSE(spots[2].has_poses);
  EXPECT_EQ(spots[2].anchor, 20u);
  expectPoint(spots[2].position, 4.0, 2.0, 1.0);  // first beside 20: 90 degrees
  EXPECT_EQ(spots[5].anchor, 20u);                // second beside 20: 150 degrees
  expectPoint(spots[5].position, 4.0 - std::sqrt(3.0), 1.0, 1.0);
  EXPECT_EQ(spots[3].anchor, 30u);                // a chain: beside 30, which sits beside 20
  expectPoint(spots[3].position, 4.0, 4.0, 1.0);
  EXPECT_EQ(spots[4].anchor, 10u);                // no link: beside the first placed state
  expectPoint(spots[4].position, 0.0, 2.0, 0.0);
  EXPECT_EQ(spots[0].anchor, 10u);
}

TEST(PlaceNodes, NothingPlacedGivesACircleAroundTheOrigin) {
  const std::vector<NodeSpot> spots = placeNodes({1, 2, 3, 4}, {}, NodePlacement(), 1.5);
  ASSERT_EQ(spots.size(), 4u);
  expectPoint(spots[0].position, 1.5, 0.0, 0.0);
  expectPoint(spots[1].position, 0.0, 1.5, 0.0);
  expectPoint(spots[2].position, -1.5, 0.0, 0.0);
  for (const NodeSpot& sp : spots) EXPECT_FALSE(sp.has_poses);
  EXPECT_TRUE(placeNodes({}, {}, NodePlacement(), 1.0).empty());
}

TEST(PlaceNodes, NonFiniteStrengthIsNoLink) {
  NodePlacement np;
  np.addPose(1, {0.0, 0.0, 0.0});
  np.addPose(2, {5.0, 0.0, 0.0});
  const std::vector<NodeSpot> spots = placeNodes({1, 2, 3}, {0, 0, 0, 0, 0, kNaN, 0, kNaN, 0}, np, 1.0);
  EXPECT_EQ(spots[2].anchor, 1u);  // the NaN link to 2 is ignored: beside the first placed
}

class TwoPlacedStates : public ::testing::Test {
 protected:
  void SetUp() override {
    placement.addPose(10, {0.0, 0.0, 0.0});
    placement.addPose(20, {4.0, 0.0, 0.0});
    spots = placeNodes({10, 20}, {}, placement, 1.0);
    params.node_radius = 0.5;
    params.min_width = 0.01;
    params.max_width = 0.11;
    params.side_offset = 0.1;
  }
  static std::vector<NodeSpot> spotsAt(const std::vector<Point3>& points) {
    NodePlacement np;
    std::vector<std::uint32_t> ids;
    for (std::size_t k = 0; k < points.size(); ++k) {
      np.addPose(static_cast<std::uint32_t>(k + 1), points[k]);
      ids.push_back(static_cast<std::uint32_t>(k + 1));
    }
    return placeNodes(ids, {}, np, 1.0);
  }
  NodePlacement placement;
  std::vector<NodeSpot> spots;
  EdgeParams params;
};

TEST_F(TwoPlacedStates, ArrowsShortenedOffsetAndWidthFollowsShare) {
  const EdgeSet set = transitionEdges(spots, {{0, 1, 0.1}, {1, 0, 0.3}}, params);
  ASSERT_TRUE(set.error.empty()) << set.error;
  ASSERT_EQ(set.edges.size(), 2u);
  const TransitionEdge& ab = set.edges[0];
  EXPECT_EQ(ab.from, 10u);
  EXPECT_EQ(ab.to, 20u);
  EXPECT_DOUBLE_EQ(ab.share, 0.1);
  // Travelling +x: its right is -y.
  expectPoint(ab.start, 0.5, -0.1, 0.0);
  expectPoint(ab.end, 3.5, -0.1, 0.0);
  EXPECT_NEAR(ab.width, 0.01 + 0.1 * 0.1, 1e-15);
  const TransitionEdge& ba = set.edges[1];
  EXPECT_EQ(ba.from, 20u);
  EXPECT_EQ(ba.to, 10u);
  // Travelling -x: its right is +y, so the two arrows do not overlap.
  expectPoint(ba.start, 3.5, 0.1, 0.0);
  expectPoint(ba.end, 0.5, 0.1, 0.0);
  EXPECT_NEAR(ba.width, 0.01 + 0.1 * 0.3, 1e-15);
}

TEST_F(TwoPlacedStates, DiagonalEdgeGeometry) {
  // distance 5, direction (0.6, 0.8), right (0.8, -0.6)
  const EdgeSet set = transitionEdges(spotsAt({{0.0, 0.0, 0.0}, {3.0, 4.0, 0.0}}), {{0, 1, 0.5}}, params);
  ASSERT_EQ(set.edges.size(), 1u);
  expectPoint(set.edges[0].start, 0.3 + 0.08, 0.4 - 0.06, 0.0);
  expectPoint(set.edges[0].end, 2.7 + 0.08, 3.6 - 0.06, 0.0);
  EXPECT_NEAR(set.edges[0].width, 0.06, 1e-15);
}

TEST_F(TwoPlacedStates, VerticalEdgeUsesXAsSide) {
  const EdgeSet set = transitionEdges(spotsAt({{0.0, 0.0, 0.0}, {0.0, 0.0, 2.0}}), {{0, 1, 0.5}}, params);
  ASSERT_EQ(set.edges.size(), 1u);
  expectPoint(set.edges[0].start, 0.1, 0.0, 0.5);
  expectPoint(set.edges[0].end, 0.1, 0.0, 1.5);
}

TEST_F(TwoPlacedStates, NodesTooCloseForAnArrow) {
  // 2 closer than 2 * 0.5 to 1; 3 at the same place as 1.
  const EdgeSet set = transitionEdges(spotsAt({{0.0, 0.0, 0.0}, {0.9, 0.0, 0.0}, {0.0, 0.0, 0.0}}),
                                      {{0, 1, 0.5}, {1, 0, 1.0}, {0, 2, 0.5}, {2, 0, 1.0}}, params);
  EXPECT_TRUE(set.edges.empty());
  EXPECT_EQ(set.too_close, 4u);
}

TEST_F(TwoPlacedStates, BadInputReported) {
  EdgeSet set = transitionEdges(spots, {{0, 2, 0.5}, {1, 1, 0.5}, {0, 1, kNaN}}, params);
  EXPECT_TRUE(set.error.empty());
  EXPECT_TRUE(set.edges.empty());
  EXPECT_EQ(set.bad_links, 3u);

  // A share above 1 (bad input) is drawn at full width, never wider.
  set = transitionEdges(spots, {{0, 1, 3.0}}, params);
  ASSERT_EQ(set.edges.size(), 1u);
  EXPECT_NEAR(set.edges[0].width, 0.11, 1e-15);

  EdgeParams bad = params;
  bad.max_width = 0.001;  // below min_width
  EXPECT_FALSE(bad.validate().empty());
  set = transitionEdges(spots, {{0, 1, 0.5}}, bad);
  EXPECT_FALSE(set.error.empty());
  EXPECT_TRUE(set.edges.empty());
  bad = params;
  bad.node_radius = kNaN;
  EXPECT_FALSE(bad.validate().empty());
  EXPECT_TRUE(EdgeParams().validate().empty());
}

TEST(NodeLabel, FeatureMeansWithUnits) {
  const std::vector<std::string> names = {"laser_area_mean", "laser_ratio", "sonar_mean"};
  const std::vector<std::string> units = {"m^2", "1", "m"};
  EXPECT_EQ(nodeLabel(3, 0.97, names, units, {12.345, 0.5, kNaN}, 3),
            "s3  stay 0.97\nlaser_area_mean = 12.3 m^2\nlaser_ratio = 0.5\nsonar_mean = n/a");
  EXPECT_EQ(nodeLabel(3, 0.97, names, units, {12.345, 0.5, kNaN}, 1), "s3  stay 0.97\nlaser_area_mean = 12.3 m^2\n+2 more");
  EXPECT_EQ(nodeLabel(12, -1.0, names, units, {1.0, 2.0, 3.0}, 0), "s12");
  EXPECT_EQ(nodeLabel(12, kNaN, {}, {}, {}, 5), "s12");
  // Fewer units than names: no unit printed, no crash.
  EXPECT_EQ(nodeLabel(1, 0.5, names, {}, {1.0, 2.0}, 5), "s1  stay 0.5\nlaser_area_mean = 1\nlaser_ratio = 2");
}

}  // namespace
}  // namespace rviz_plugins
}  // namespace topo_em

// MapClassifier (map_classifier.h): observations read in today's map.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "topo_em/rviz/map_classifier.h"

namespace topo_em {
namespace rviz_plugins {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Two states in (area, variance): id 7 at (0, 0), id 9 at (10, 100), unit-ish covariances.
MapClassifier twoStates() {
  MapClassifier c;
  EXPECT_EQ(c.setMap({"area", "variance"}, {7, 9}, {0.5, 0.5}, {{0.0, 0.0}, {10.0, 100.0}},
                     {{1.0, 0.0, 0.0, 4.0}, {1.0, 0.0, 0.0, 4.0}}),
            "");
  return c;
}

TEST(MapClassifier, NearestStateByResponsibility) {
  const MapClassifier c = twoStates();
  std::uint32_t id = 0;
  ASSERT_TRUE(c.classify({"area", "variance"}, {1.0, 2.0}, &id));
  EXPECT_EQ(id, 7u);
  ASSERT_TRUE(c.classify({"area", "variance"}, {8.0, 90.0}, &id));
  EXPECT_EQ(id, 9u);
  // Names in another order, an extra feature the map lacks, a missing one.
  ASSERT_TRUE(c.classify({"sonar", "variance", "area"}, {3.0, 95.0, kNaN}, &id));
  EXPECT_EQ(id, 9u);
  // Equal weights, equal covariances: the boundary is the midpoint along area (5).
  ASSERT_TRUE(c.classify({"area"}, {4.9}, &id));
  EXPECT_EQ(id, 7u);
  ASSERT_TRUE(c.classify({"area"}, {5.1}, &id));
  EXPECT_EQ(id, 9u);
}

TEST(MapClassifier, NothingObservedOrNoMapIsNoAnswer) {
  const MapClassifier c = twoStates();
  std::uint32_t id = 42;
  EXPECT_FALSE(c.classify({"area", "variance"}, {kNaN, kNaN}, &id));
  EXPECT_FALSE(c.classify({"other"}, {1.0}, &id));
  EXPECT_FALSE(c.classify({"area"}, {1.0, 2.0}, &id));  // sizes disagree
  EXPECT_EQ(id, 42u);
  MapClassifier empty;
  EXPECT_FALSE(empty.hasMap());
  EXPECT_FALSE(empty.classify({"area"}, {1.0}, &id));
}

TEST(MapClassifier, UnusableMapsAreRefused) {
  MapClassifier c = twoStates();
  EXPECT_NE(c.setMap({"a"}, {1}, {1.0}, {{0.0}}, {{-1.0}}), "");  // not SPD
  EXPECT_FALSE(c.hasMap());
  EXPECT_NE(c.setMap({"a", "b"}, {1}, {1.0}, {{0.0}}, {{1.0}}), "");  // mean too short
  EXPECT_NE(c.setMap({"a"}, {1, 2}, {1.0}, {{0.0}}, {{1.0}}), "");    // fields differ
  EXPECT_NE(c.setMap({"a"}, {1}, {1.0}, {{kNaN}}, {{1.0}}), "");
  EXPECT_NE(c.setMap({}, {}, {}, {}, {}), "");
}

}  // namespace
}  // namespace rviz_plugins
}  // namespace topo_em

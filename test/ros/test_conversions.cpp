// Message <-> core conversions, without a master.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "topo_em/ros/conversions.h"

namespace topo_em {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

core::TopoMap twoStateMap() {
  core::TopoMap map;
  map.feature_names = {"a", "b"};
  map.feature_units = {"m^2", "m^4"};
  for (int k = 0; k < 2; ++k) {
    core::MapState s;
    s.id = 7 + 3 * k;
    s.weight = k == 0 ? 0.25 : 0.75;
    s.mean = Eigen::Vector2d(1.0 + k, -2.0 - k);
    s.covariance = Eigen::Matrix2d::Identity() * (1.0 + k);
    s.covariance(0, 1) = 0.1 * (k + 1);  // symmetric, asymmetric storage order must not matter
    s.covariance(1, 0) = 0.1 * (k + 1);
    s.observation_count = 10.0 * (k + 1);
    s.entropy = 1.5 + k;
    map.states.push_back(s);
  }
  map.transitions.resize(2, 2);
  map.transitions << 0.9, 0.1, 0.3, 0.7;
  map.transition_counts.resize(2, 2);
  map.transition_counts << 9.0, 1.0, 3.0, 7.5;
  map.lineage = {{2, 7, 1.0}, {4, 10, 0.25}};
  map.report.observations_used = 40;
  map.report.em_iterations = 12;
  map.report.log_likelihood = -123.5;
  map.report.delta = 0.002;
  map.report.converged = true;
  map.report.autocorrelation_time = 6.5;
  map.report.effective_observations = 40.0 / 6.5;
  map.stamp = 1000.25;
  return map;
}

TEST(Conversions, TopoMapRoundTripIsExact) {
  const core::TopoMap map = twoStateMap();
  const TopoMap msg = toMsg(map);
  ASSERT_EQ(msg.states.size(), 2u);
  EXPECT_EQ(msg.states[1].id, 10u);
  // Row-major covariance and transitions.
  EXPECT_EQ(msg.states[1].covariance, (std::vector<double>{2.0, 0.2, 0.2, 2.0}));
  EXPECT_EQ(msg.transitions, (std::vector<double>{0.9, 0.1, 0.3, 0.7}));
  EXPECT_EQ(msg.transition_counts, (std::vector<double>{9.0, 1.0, 3.0, 7.5}));
  ASSERT_EQ(msg.lineage.size(), 2u);
  EXPECT_EQ(msg.lineage[1].old_id, 4u);
  EXPECT_EQ(msg.lineage[1].new_id, 10u);
  EXPECT_EQ(msg.lineage[1].fraction, 0.25);
  EXPECT_EQ(msg.header.stamp, ros::Time(1000, 250000000));

  core::TopoMap back;
  std::string error;
  ASSERT_TRUE(fromMsg(msg, &back, &error)) << error;
  EXPECT_EQ(msg.autocorrelation_time, 6.5);
  EXPECT_EQ(back.report.autocorrelation_time, 6.5);
  EXPECT_EQ(back.report.effective_observations, 40.0 / 6.5);
  EXPECT_EQ(back.feature_names, map.feature_names);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(back.states[k].id, map.states[k].id);
    EXPECT_EQ(back.states[k].mean, map.states[k].mean);
    EXPECT_EQ(back.states[k].covariance, map.states[k].covariance);
    EXPECT_EQ(back.states[k].weight, map.states[k].weight);
  }
  EXPECT_EQ(back.transitions, map.transitions);
  EXPECT_EQ(back.transition_counts, map.transition_counts);
  ASSERT_EQ(back.lineage.size(), 2u);
  EXPECT_EQ(back.lineage[0].old_id, 2u);
  EXPECT_EQ(back.lineage[0].new_id, 7u);
  EXPECT_EQ(back.lineage[0].fraction, 1.0);
  EXPECT_EQ(back.report.em_iterations, 12);
  EXPECT_EQ(msg.covariance_type, "full");
  EXPECT_EQ(back.covariance_type, "full");
}

TEST(Conversions, TopoMapCovarianceTypeRoundTripsAndAnEmptyOneIsFull) {
  core::TopoMap map = twoStateMap();
  map.states[1].covariance = map.states[0].covariance;
  map.covariance_type = "tied";
  ASSERT_EQ(map.validate(), "");
  TopoMap msg = toMsg(map);
  EXPECT_EQ(msg.covariance_type, "tied");
  core::TopoMap back;
  std::string error;
  ASSERT_TRUE(fromMsg(msg, &back, &error)) << error;
  EXPECT_EQ(back.covariance_type, "tied");
  msg.covariance_type = "";  // a message built without the field
  ASSERT_TRUE(fromMsg(msg, &back, &error)) << error;
  EXPECT_EQ(back.covariance_type, "full");
  msg.covariance_type = "diagonal";  // but the covariances have off-diagonal entries
  EXPECT_FALSE(fromMsg(msg, &back, &error));
  EXPECT_NE(error.find("not diagonal"), std::string::npos) << error;
}

TEST(Conversions, InconsistentTopoMapIsRejectedAndTargetKept) {
  TopoMap msg = toMsg(twoStateMap());
  msg.states[0].covariance.pop_back();
  core::TopoMap target = twoStateMap();
  target.stamp = 5.0;
  std::string error;
  EXPECT_FALSE(fromMsg(msg, &target, &error));
  EXPECT_NE(error.find("covariance"), std::string::npos) << error;
  EXPECT_EQ(target.stamp, 5.0);

  msg = toMsg(twoStateMap());
  msg.transitions.resize(3);
  EXPECT_FALSE(fromMsg(msg, &target, &error));
  msg = toMsg(twoStateMap());
  msg.states[0].weight = 0.9;  // weights no longer sum to 1
  EXPECT_FALSE(fromMsg(msg, &target, &error));
  msg = toMsg(twoStateMap());
  msg.transition_counts.resize(3);
  EXPECT_FALSE(fromMsg(msg, &target, &error));
  EXPECT_NE(error.find("transition count"), std::string::npos) << error;
  msg = toMsg(twoStateMap());
  msg.lineage[0].new_id = 99;  // not a state of the map
  EXPECT_FALSE(fromMsg(msg, &target, &error));
  EXPECT_NE(error.find("lineage"), std::string::npos) << error;
  EXPECT_EQ(target.stamp, 5.0);
}

TEST(Conversions, ObservationNeverCarriesNaN) {
  FeatureSet set{{"a", "b", "c"}, {"m^2", "m^4", "1"}, Eigen::Vector3d(0, 0, 0),
                 Eigen::Vector3d(10, std::numeric_limits<double>::infinity(), 1)};
  std_msgs::Header header;
  header.stamp = ros::Time(3.5);
  const Observation msg = toObservationMsg(header, set, Eigen::Vector3d(1.5, kNaN, std::numeric_limits<double>::infinity()));
  ASSERT_EQ(msg.features.size(), 3u);
  EXPECT_FALSE(msg.features[0].missing);
  EXPECT_EQ(msg.features[0].value, 1.5);
  EXPECT_EQ(msg.features[0].unit, "m^2");
  EXPECT_TRUE(msg.features[1].missing);
  EXPECT_TRUE(msg.features[2].missing);
  for (const Feature& f : msg.features) {
    EXPECT_TRUE(std::isfinite(f.value));
    EXPECT_TRUE(std::isfinite(f.lower));
    EXPECT_TRUE(std::isfinite(f.upper));
  }
  EXPECT_EQ(msg.features[1].upper, 0.0);  // non-finite bound published as 0
  const FeatureSet back = featureSet(msg);
  EXPECT_EQ(back.names, set.names);
  EXPECT_EQ(back.upper[0], 10.0);
}

TEST(Conversions, ObservationToVectorMatchesByName) {
  Observation msg;
  auto add = [&msg](const std::string& name, double value, bool missing) {
    Feature f;
    f.name = name;
    f.value = value;
    f.missing = missing;
    msg.features.push_back(f);
  };
  add("c", 3.0, false);
  add("a", 1.0, false);
  add("b", 2.0, true);
  add("z", 9.0, false);  // not in the map
  Eigen::VectorXd v;
  const ObservationMatch m = observationToVector(msg, {"a", "b", "c", "d"}, &v);
  ASSERT_EQ(v.size(), 4);
  EXPECT_EQ(v[0], 1.0);
  EXPECT_TRUE(std::isnan(v[1]));  // flagged missing
  EXPECT_EQ(v[2], 3.0);
  EXPECT_TRUE(std::isnan(v[3]));  // absent from the message
  EXPECT_EQ(m.observed, 2);
  EXPECT_EQ(m.absent, 1);
  ASSERT_EQ(m.unknown.size(), 1u);
  EXPECT_EQ(m.unknown[0], "z");
}

TEST(Conversions, StateMessageFromFilterUpdate) {
  core::HmmFilter filter;
  ASSERT_EQ(filter.setMap(twoStateMap()), "");
  const core::HmmUpdate u = filter.update(Eigen::Vector2d(2.0, -3.0));  // the mean of state id 10
  std_msgs::Header header;
  header.stamp = ros::Time(12.0);
  const State msg = toStateMsg(header, u, filter.model(), ros::Time(1000.25));
  ASSERT_EQ(msg.belief.size(), 2u);
  EXPECT_EQ(msg.state_ids, (std::vector<uint32_t>{7, 10}));
  EXPECT_EQ(msg.state_id, 10u);
  EXPECT_NEAR(msg.belief[0] + msg.belief[1], 1.0, 1e-12);
  EXPECT_EQ(msg.probability, msg.belief[1]);
  EXPECT_EQ(msg.observed_features, 2u);
  EXPECT_TRUE(std::isfinite(msg.log_likelihood));

  core::HmmFilter no_map;
  const State empty = toStateMsg(header, no_map.update(Eigen::Vector2d(0, 0)), no_map.model(), ros::Time(0));
  EXPECT_TRUE(empty.belief.empty());
}

// 181 beams of 2 m over the front half plane, 1 degree apart.
sensor_msgs::LaserScan halfDiscScan() {
  sensor_msgs::LaserScan scan;
  scan.angle_min = -M_PI / 2;
  scan.angle_max = M_PI / 2;
  scan.angle_increment = M_PI / 180;
  scan.range_min = 0.1f;
  scan.range_max = 30.0f;
  scan.ranges.assign(181, 2.0f);
  return scan;
}

TEST(Conversions, ScanViewPointsIntoTheMessageAndRefusesContradictions) {
  sensor_msgs::LaserScan scan = halfDiscScan();
  core::ScanGeometryStatus geometry;
  core::LaserScanView v = toScanView(scan, &geometry);
  EXPECT_EQ(geometry, core::ScanGeometryStatus::kOk);
  EXPECT_EQ(v.ranges, scan.ranges.data());
  EXPECT_EQ(v.size, 181u);
  EXPECT_DOUBLE_EQ(v.angle_increment, scan.angle_increment);
  scan.ranges.resize(90);  // half the beams the angles promise
  v = toScanView(scan, &geometry);
  EXPECT_EQ(geometry, core::ScanGeometryStatus::kInconsistentSize);
  EXPECT_EQ(v.size, 0u);
}

TEST(Conversions, LaserReadingReportsTheFirstGeometryProblem) {
  sensor_msgs::LaserScan scan = halfDiscScan();
  const core::LaserFreeAreaCalculator calc{core::LaserFreeAreaCalculator::Params()};
  core::ScanGeometryStatus geometry;
  // A half disc of radius 2 m, polygon of 181 beams: 180 triangles of 2 * 2 * sin(1 deg) / 2.
  core::LaserFreeArea r = laserReading(calc, scan, &geometry);
  EXPECT_EQ(geometry, core::ScanGeometryStatus::kOk);
  ASSERT_TRUE(r.usable);
  EXPECT_NEAR(r.area, 180 * 2.0 * std::sin(M_PI / 180), 1e-4);
  // Range limits: not seen by the angle check, found by compute().
  scan.range_min = 40.0f;
  r = laserReading(calc, scan, &geometry);
  EXPECT_EQ(geometry, core::ScanGeometryStatus::kBadRangeLimits);
  EXPECT_FALSE(r.usable);
  // Both wrong: the angle check's finding is the one reported.
  scan.ranges.resize(90);
  laserReading(calc, scan, &geometry);
  EXPECT_EQ(geometry, core::ScanGeometryStatus::kInconsistentSize);
}

TEST(Conversions, CloudPointsAndPlanarTransform) {
  sensor_msgs::PointCloud cloud;
  geometry_msgs::Point32 p;
  p.x = 1.0f;
  p.y = 2.0f;
  cloud.points.push_back(p);
  std::vector<core::Point2> points = toPoints(cloud);
  ASSERT_EQ(points.size(), 1u);
  // 90 degrees about z, then 0.5 m along x: (1, 2) -> (-2, 1) + (0.5, 0).
  geometry_msgs::Transform t;
  t.translation.x = 0.5;
  t.rotation.z = std::sin(M_PI / 4);
  t.rotation.w = std::cos(M_PI / 4);
  transformPoints(t, &points);
  EXPECT_NEAR(points[0].x, -1.5, 1e-6);
  EXPECT_NEAR(points[0].y, 1.0, 1e-6);

  sensor_msgs::PointCloud2 cloud2;
  cloud2.height = 1;
  cloud2.width = 2;
  sensor_msgs::PointField fx, fy;
  fx.name = "x";
  fx.offset = 0;
  fx.datatype = sensor_msgs::PointField::FLOAT32;
  fx.count = 1;
  fy = fx;
  fy.name = "y";
  fy.offset = 4;
  cloud2.fields = {fx, fy};
  cloud2.point_step = 8;
  cloud2.row_step = 16;
  const float xy[4] = {1.5f, -2.0f, 3.0f, 0.25f};
  cloud2.data.resize(16);
  std::memcpy(cloud2.data.data(), xy, 16);
  points = toPoints(cloud2);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[1].x, 3.0);
  EXPECT_EQ(points[1].y, 0.25);
  cloud2.data.resize(8);  // less data than the header says
  EXPECT_TRUE(toPoints(cloud2).empty());
}

// A two-point cloud {(1.5, -2), (3, 0.25)} with x and y of `size` bytes (4 or 8) and `type`.
sensor_msgs::PointCloud2 twoPointCloud(std::uint8_t type, std::uint32_t size) {
  sensor_msgs::PointCloud2 c;
  c.height = 1;
  c.width = 2;
  sensor_msgs::PointField f;
  f.datatype = type;
  f.count = 1;
  f.name = "x";
  f.offset = 0;
  c.fields.push_back(f);
  f.name = "y";
  f.offset = size;
  c.fields.push_back(f);
  c.point_step = 2 * size;
  c.row_step = 2 * c.point_step;
  c.data.assign(c.row_step, 0);
  if (size == 4) {
    const float v[4] = {1.5f, -2.0f, 3.0f, 0.25f};
    std::memcpy(c.data.data(), v, sizeof v);
  } else if (size == 8) {
    const double v[4] = {1.5, -2.0, 3.0, 0.25};
    std::memcpy(c.data.data(), v, sizeof v);
  }
  return c;
}

// Layouts real drivers send are read; broken ones give no points and say so, never a read
// past the data (the iterator this replaced ran off the end on some of these).
TEST(Conversions, CloudToBaseByTfOrRefused) {
  tf2::BufferCore tf;
  geometry_msgs::TransformStamped t;  // base_link <- sonar: 1 m ahead, turned 90 deg left
  t.header.frame_id = "base_link";
  t.header.stamp = ros::Time(10.0);
  t.child_frame_id = "sonar";
  t.transform.translation.x = 1.0;
  t.transform.rotation.z = std::sin(M_PI / 4);
  t.transform.rotation.w = std::cos(M_PI / 4);
  ASSERT_TRUE(tf.setTransform(t, "test", /*is_static=*/true));
  std_msgs::Header header;
  header.stamp = ros::Time(12.0);
  header.frame_id = "sonar";
  std::vector<core::Point2> points{{2.0, 0.0}};  // 2 m along the sonar's x: 2 m left of it
  std::string error;
  ASSERT_TRUE(cloudToBase(tf, "base_link", header, &points, &error)) << error;
  EXPECT_NEAR(points[0].x, 1.0, 1e-12);
  EXPECT_NEAR(points[0].y, 2.0, 1e-12);
  header.frame_id = "base_link";  // already in the base frame: untouched
  ASSERT_TRUE(cloudToBase(tf, "base_link", header, &points, &error));
  EXPECT_NEAR(points[0].x, 1.0, 1e-12);
  header.frame_id = "rear_sonar";  // no transform: refused, points kept
  EXPECT_FALSE(cloudToBase(tf, "base_link", header, &points, &error));
  EXPECT_NE(error.find("rear_sonar"), std::string::npos) << error;
  EXPECT_NEAR(points[0].y, 2.0, 1e-12);
}

TEST(Conversions, PointCloud2LayoutsReadOrRefused) {
  using PF = sensor_msgs::PointField;
  auto expectPoints = [](const sensor_msgs::PointCloud2& c, const char* what) {
    bool malformed = true;
    const std::vector<core::Point2> p = toPoints(c, &malformed);
    EXPECT_FALSE(malformed) << what;
    ASSERT_EQ(p.size(), 2u) << what;
    EXPECT_EQ(p[0].x, 1.5) << what;
    EXPECT_EQ(p[0].y, -2.0) << what;
    EXPECT_EQ(p[1].x, 3.0) << what;
    EXPECT_EQ(p[1].y, 0.25) << what;
  };
  auto expectMalformed = [](const sensor_msgs::PointCloud2& c, const char* what) {
    bool malformed = false;
    EXPECT_TRUE(toPoints(c, &malformed).empty()) << what;
    EXPECT_TRUE(malformed) << what;
  };
  expectPoints(twoPointCloud(PF::FLOAT32, 4), "float32");
  expectPoints(twoPointCloud(PF::FLOAT64, 8), "float64");
  sensor_msgs::PointCloud2 c = twoPointCloud(PF::FLOAT32, 4);
  c.is_bigendian = true;  // the same values, bytes swapped
  for (std::size_t i = 0; i < c.data.size(); i += 4) std::reverse(c.data.begin() + i, c.data.begin() + i + 4);
  expectPoints(c, "big-endian");
  c = twoPointCloud(PF::FLOAT32, 4);
  c.row_step = 20;  // 4 bytes of padding at the end of the row
  c.data.resize(20);
  expectPoints(c, "row padding");

  c = twoPointCloud(PF::FLOAT32, 4);
  c.data.push_back(0);
  expectMalformed(c, "a trailing byte");
  c = twoPointCloud(PF::FLOAT32, 4);
  c.point_step = 0;
  expectMalformed(c, "point_step 0");
  c = twoPointCloud(PF::FLOAT32, 4);
  c.fields[1].offset = 6;  // y would straddle the next point
  expectMalformed(c, "y past point_step");
  expectMalformed(twoPointCloud(PF::INT8, 1), "INT8 coordinates");
  c = twoPointCloud(PF::FLOAT32, 4);
  c.fields[0].name = "range";
  expectMalformed(c, "no x field");
  c = twoPointCloud(PF::FLOAT32, 4);
  c.height = 2;  // the header promises a second row the data does not hold
  expectMalformed(c, "a missing row");

  c = twoPointCloud(PF::FLOAT32, 4);
  c.width = 0;
  bool malformed = true;
  EXPECT_TRUE(toPoints(c, &malformed).empty());
  EXPECT_FALSE(malformed) << "an empty cloud is a reading without echoes, not a broken one";
}

TEST(Conversions, RosTimeOfBadSecondsIsZero) {
  EXPECT_EQ(toRosTime(-1.0), ros::Time(0));
  EXPECT_EQ(toRosTime(kNaN), ros::Time(0));
  EXPECT_EQ(toRosTime(1e12), ros::Time(0));
  EXPECT_EQ(toRosTime(2.5), ros::Time(2, 500000000));
}

}  // namespace
}  // namespace topo_em

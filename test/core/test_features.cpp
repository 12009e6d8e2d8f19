// Windowed statistics, the feature registry and missing values.
#include "topo_em/core/features.h"

#include <cmath>
#include <vector>
#include <limits>

#include <gtest/gtest.h>

#include "topo_em/core/stamp_sync.h"

namespace topo_em {
namespace core {
namespace {

FreeAreaReading reading(double area, double range_mean = 1.0) {
  FreeAreaReading r;
  r.usable = true;
  r.area = area;
  r.perimeter = 10.0;
  r.compactness = 0.5;
  r.range_mean = range_mean;
  r.range_std = 0.25;
  r.max_range_ratio = 0.1;
  r.discontinuity_ratio = 0.2;
  r.counts.total = 10;
  r.counts.returns = 9;
  r.counts.no_return = 1;
  return r;
}

FreeAreaReading unusable() {
  FreeAreaReading r;
  r.counts.total = 10;
  r.counts.dropped = 10;
  return r;
}

TEST(WindowedStatistic, HandComputedSequence) {
  WindowedStatistic::Params p;
  p.window = 1.0;
  p.min_count = 3;
  WindowedStatistic w(p);
  EXPECT_EQ(w.add(0.0, 1.0), WindowedStatistic::AddResult::kAdded);
  w.add(0.3, 2.0);
  EXPECT_FALSE(w.ready(0.3));
  w.add(0.6, 4.0);
  EXPECT_TRUE(w.ready(0.6));
  w.add(0.9, 7.0);
  // 1 2 4 7: mean 3.5, population variance (6.25 + 2.25 + 0.25 + 12.25) / 4 = 5.25.
  WindowedStatistic::Moments m = w.moments(0.9);
  EXPECT_EQ(m.count, 4u);
  EXPECT_DOUBLE_EQ(m.mean, 3.5);
  EXPECT_DOUBLE_EQ(m.variance, 5.25);
  // At 1.2 the window (0.2, 1.2] drops the sample at 0.0: 2 4 7 3, mean 4, variance 14 / 4.
  w.add(1.2, 3.0);
  m = w.moments(1.2);
  EXPECT_EQ(m.count, 4u);
  EXPECT_DOUBLE_EQ(m.mean, 4.0);
  EXPECT_DOUBLE_EQ(m.variance, 3.5);
  // A query later than every sample sees only what is still inside its window: (1.05, 2.05].
  m = w.moments(2.05);
  EXPECT_EQ(m.count, 1u);
  EXPECT_DOUBLE_EQ(m.mean, 3.0);
  EXPECT_DOUBLE_EQ(m.variance, 0.0);
  EXPECT_EQ(w.moments(5.0).count, 0u);
}

TEST(WindowedStatistic, DuplicatesBackwardsAndNonFinite) {
  WindowedStatistic w;
  w.add(10.0, 1.0);
  w.add(10.5, 2.0);
  EXPECT_EQ(w.add(10.5, 9.0), WindowedStatistic::AddResult::kDuplicate);
  EXPECT_EQ(w.add(10.6, std::nan("")), WindowedStatistic::AddResult::kRejected);
  EXPECT_EQ(w.add(std::numeric_limits<double>::infinity(), 1.0), WindowedStatistic::AddResult::kRejected);
  EXPECT_EQ(w.size(), 2u);
  EXPECT_EQ(w.add(3.0, 5.0), WindowedStatistic::AddResult::kReset);
  EXPECT_EQ(w.size(), 1u);
  EXPECT_DOUBLE_EQ(w.moments(3.0).mean, 5.0);
}

TEST(WindowedStatistic, Validate) {
  WindowedStatistic::Params p;
  EXPECT_EQ(p.validate(), "");
  p.window = 0.0;
  EXPECT_NE(p.validate(), "");
  p.window = 1.0;
  p.min_count = 0;
  EXPECT_NE(p.validate(), "");
}

TEST(FeatureExtractor, DefaultsAreThePapersFourFeatures) {
  const FeatureExtractor fx;
  ASSERT_TRUE(fx.ok()) << fx.error();
  const std::vector<std::string> names = {"laser_area_mean", "laser_area_variance", "sonar_area_mean",
                                          "sonar_area_variance"};
  EXPECT_EQ(fx.featureNames(), names);
  const std::vector<std::string> units = {"m^2", "m^4", "m^2", "m^4"};
  EXPECT_EQ(fx.featureUnits(), units);
  const auto bounds = fx.featureBounds();
  const double laser_area = 0.5 * 80.0 * 80.0 * 3.14159265358979323846;
  EXPECT_NEAR(bounds.second[0], laser_area, 1e-6);
  EXPECT_NEAR(bounds.second[1], 0.25 * laser_area * laser_area, 1e-3);
  EXPECT_EQ(bounds.first[0], 0.0);
  EXPECT_EQ(bounds.first[3], 0.0);
}

FeatureExtractor::Params twoSensors() {
  FeatureExtractor::Params p;
  p.sensors = {{"laser", SensorKind::kLaser, 1.0, 10.0, 100.0}, {"sonar", SensorKind::kSonar, 0.5, 5.0, 50.0}};
  p.window = 1.0;
  p.min_count = 3;
  p.time_reset_threshold = 0.5;
  return p;
}

TEST(FeatureExtractor, WindowedMeanAndVarianceAsHandComputed) {
  FeatureExtractor fx(twoSensors());
  ASSERT_TRUE(fx.ok()) << fx.error();
  const double stamps[] = {0.0, 0.3, 0.6, 0.9};
  const double laser[] = {1.0, 2.0, 4.0, 7.0};
  const double sonar[] = {3.0, 3.0, 5.0, 5.0};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(fx.addLaser("laser", stamps[i], reading(laser[i])), AddStatus::kAdded);
    EXPECT_EQ(fx.addSonar("sonar", stamps[i] + 0.05, reading(sonar[i])), AddStatus::kAdded);
  }
  const Observation o = fx.observe(0.96);
  ASSERT_EQ(o.values.size(), 4);
  EXPECT_DOUBLE_EQ(o.values[0], 3.5);
  EXPECT_DOUBLE_EQ(o.values[1], 5.25);
  EXPECT_DOUBLE_EQ(o.values[2], 4.0);  // window (-0.04, 0.96]: 3 3 5 5
  EXPECT_DOUBLE_EQ(o.values[3], 1.0);
  EXPECT_FALSE(o.allMissing());
  for (bool m : o.missing) EXPECT_FALSE(m);
  EXPECT_NEAR(o.newest_reading_stamp, 0.95, 1e-12);  // the sonar's last stamp, not the query
  EXPECT_EQ(o.names, fx.featureNames());
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kOk);
}

TEST(FeatureExtractor, MissingSensorsAreNaNNotZeroNorStale) {
  FeatureExtractor fx(twoSensors());
  for (int i = 0; i < 5; ++i) fx.addLaser("laser", 0.1 * i, reading(2.0));
  // The sonar never spoke.
  Observation o = fx.observe(0.4);
  EXPECT_FALSE(o.missing[0]);
  EXPECT_TRUE(o.missing[2] && o.missing[3]);
  EXPECT_TRUE(std::isnan(o.values[2]) && std::isnan(o.values[3]));
  EXPECT_EQ(o.sensor_status[1], SensorStatus::kNeverSeen);

  // Laser silent for more than its 1 s timeout.
  o = fx.observe(0.4 + 1.01);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kTimedOut);
  EXPECT_TRUE(o.missing[0] && o.missing[1]);
  EXPECT_TRUE(std::isnan(o.values[0]));
  EXPECT_TRUE(o.allMissing());
  EXPECT_DOUBLE_EQ(o.newest_reading_stamp, 1.41);  // nothing observed: the query stamp

  // Within the timeout but past the window: too few samples.
  o = fx.observe(0.4 + 0.95);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kTooFewSamples);
  EXPECT_TRUE(o.missing[0]);

  // The newest reading unusable: missing although the window holds usable ones.
  EXPECT_EQ(fx.addLaser("laser", 0.5, unusable()), AddStatus::kUnusable);
  o = fx.observe(0.5);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kUnusable);
  EXPECT_TRUE(o.missing[0] && o.missing[1]);
  // ...and back as soon as a usable one arrives (the window kept its earlier samples).
  fx.addLaser("laser", 0.6, reading(2.0));
  o = fx.observe(0.6);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kOk);
  EXPECT_DOUBLE_EQ(o.values[0], 2.0);
  EXPECT_EQ(fx.counters().sensors[0].unusable, 1u);
  EXPECT_EQ(fx.counters().sensors[0].usable, 6u);
}

TEST(FeatureExtractor, MinCountGatesTheWindow) {
  FeatureExtractor fx(twoSensors());
  fx.addSonar("sonar", 1.0, reading(1.0));
  fx.addSonar("sonar", 1.1, reading(1.0));
  EXPECT_EQ(fx.observe(1.1).sensor_status[1], SensorStatus::kTooFewSamples);
  fx.addSonar("sonar", 1.2, reading(4.0));
  const Observation o = fx.observe(1.2);
  EXPECT_EQ(o.sensor_status[1], SensorStatus::kOk);
  EXPECT_DOUBLE_EQ(o.values[2], 2.0);
  EXPECT_DOUBLE_EQ(o.values[3], 2.0);  // 1 1 4: mean 2, squared deviations 1 1 4 -> 6 / 3
}

TEST(FeatureExtractor, StampsDuplicatesOutOfOrderAndBagLoops) {
  FeatureExtractor fx(twoSensors());
  for (int i = 0; i < 5; ++i) ASSERT_EQ(fx.addLaser("laser", 100.0 + 0.1 * i, reading(1.0)), AddStatus::kAdded);
  EXPECT_EQ(fx.addLaser("laser", 100.4, reading(9.0)), AddStatus::kDuplicate);
  EXPECT_EQ(fx.addLaser("laser", 100.2, reading(9.0)), AddStatus::kOutOfOrder);
  EXPECT_EQ(fx.addLaser("laser", std::nan(""), reading(9.0)), AddStatus::kBadStamp);
  EXPECT_DOUBLE_EQ(fx.observe(100.4).values[0], 1.0);  // none of the rejected got in
  fx.addSonar("sonar", 100.3, reading(1.0));

  // A rosbag loop: back by 80 s. Every window (the sonar's too) is cleared.
  EXPECT_EQ(fx.addLaser("laser", 20.0, reading(5.0)), AddStatus::kTimeReset);
  Observation o = fx.observe(20.0);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kTooFewSamples);
  EXPECT_EQ(o.sensor_status[1], SensorStatus::kNeverSeen);
  fx.addLaser("laser", 20.1, reading(5.0));
  fx.addLaser("laser", 20.2, reading(8.0));
  o = fx.observe(20.2);
  EXPECT_DOUBLE_EQ(o.values[0], 6.0);
  // The sonar's old-timeline stamp is welcome again after the reset.
  EXPECT_EQ(fx.addSonar("sonar", 20.15, reading(1.0)), AddStatus::kAdded);

  const SensorCounters& c = fx.counters().sensors[0];
  EXPECT_EQ(c.duplicate, 1u);
  EXPECT_EQ(c.out_of_order, 1u);
  EXPECT_EQ(c.bad_stamp, 1u);
  EXPECT_EQ(c.time_resets, 1u);
  EXPECT_EQ(fx.counters().time_resets, 1u);
  EXPECT_EQ(c.messages, 11u);
  EXPECT_EQ(c.ranges.total, 80u);  // 8 accepted readings x 10
}

TEST(FeatureExtractor, UnknownSensorsAndWrongKinds) {
  FeatureExtractor fx(twoSensors());
  EXPECT_EQ(fx.addLaser("front_laser", 1.0, reading(1.0)), AddStatus::kUnknownSensor);
  EXPECT_EQ(fx.addSonar("laser", 1.0, reading(1.0)), AddStatus::kWrongKind);
  EXPECT_EQ(fx.counters().unknown_sensor, 1u);
  EXPECT_EQ(fx.counters().sensors[0].wrong_kind, 1u);
  EXPECT_EQ(fx.observe(1.0).sensor_status[0], SensorStatus::kNeverSeen);
}

TEST(FeatureExtractor, RegistrySwitchesFeaturesOnByName) {
  FeatureExtractor::Params p = twoSensors();
  p.sensors.push_back({"laser_rear", SensorKind::kLaser, 1.0, 20.0, 200.0});
  p.features = {"laser_range_mean", "laser_rear_area_mean", "laser_discontinuity_ratio", "sonar_compactness",
                "sonar_range_std", "laser_max_range_ratio", "laser_area_variance"};
  p.min_count = 1;
  FeatureExtractor fx(p);
  ASSERT_TRUE(fx.ok()) << fx.error();
  EXPECT_EQ(fx.featureNames(), p.features);
  const std::vector<std::string> units = {"m", "m^2", "1", "1", "m", "1", "m^4"};
  EXPECT_EQ(fx.featureUnits(), units);
  EXPECT_EQ(fx.features()[1].sensor, "laser_rear");
  const auto b = fx.featureBounds();
  EXPECT_EQ(b.second[0], 10.0);   // laser max_range
  EXPECT_EQ(b.second[1], 200.0);  // laser_rear max_area
  EXPECT_EQ(b.second[4], 2.5);    // sonar max_range / 2
  EXPECT_EQ(b.second[6], 2500.0);  // 100^2 / 4

  fx.addLaser("laser", 1.0, reading(3.0, 4.0));
  fx.addLaser("laser_rear", 1.0, reading(7.0));
  fx.addSonar("sonar", 1.0, reading(1.0));
  const Observation o = fx.observe(1.0);
  EXPECT_DOUBLE_EQ(o.values[0], 4.0);
  EXPECT_DOUBLE_EQ(o.values[1], 7.0);
  EXPECT_DOUBLE_EQ(o.values[2], 0.2);
  EXPECT_DOUBLE_EQ(o.values[3], 0.5);
  EXPECT_DOUBLE_EQ(o.values[4], 0.25);
  EXPECT_DOUBLE_EQ(o.values[5], 0.1);
  EXPECT_DOUBLE_EQ(o.values[6], 0.0);  // one sample: population variance 0

  const std::vector<std::string> laser_keys = FeatureExtractor::availableKeys(SensorKind::kLaser);
  const std::vector<std::string> sonar_keys = FeatureExtractor::availableKeys(SensorKind::kSonar);
  // discontinuity_ratio and the scan-geometry keys: lasers only.
  EXPECT_EQ(laser_keys.size(), sonar_keys.size() + 7);
}

FreeAreaReading geometryReading(double elongation, bool shape_defined = true) {
  FreeAreaReading r = reading(5.0);
  r.perimeter = 12.0;
  r.jump_mean = 0.4;
  r.jump_std = 0.3;
  r.capped_ratio = 0.25;
  r.shape_defined = shape_defined;
  r.elongation = shape_defined ? elongation : 0.0;
  r.centroid_distance = shape_defined ? 2.0 * elongation : 0.0;
  return r;
}

TEST(FeatureExtractor, ScanGeometryKeysWithUnitsAndBounds) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"laser_perimeter", "laser_elongation", "laser_centroid_distance", "laser_jump_mean",
                "laser_jump_std", "laser_capped_ratio"};
  p.min_count = 1;
  FeatureExtractor fx(p);
  ASSERT_TRUE(fx.ok()) << fx.error();
  const std::vector<std::string> units = {"m", "1", "m", "m", "m", "1"};
  EXPECT_EQ(fx.featureUnits(), units);
  const auto b = fx.featureBounds();
  // The laser: max_range 10 m, max_area 100 m^2 = a 2 rad fan; its boundary 2 x 10 + 2 x 10 m,
  // the nominal perimeter bound 16 times that.
  EXPECT_DOUBLE_EQ(b.second[0], 640.0);
  EXPECT_EQ(b.second[1], 1.0);
  EXPECT_EQ(b.second[2], 10.0);
  EXPECT_EQ(b.second[3], 10.0);
  EXPECT_EQ(b.second[4], 5.0);
  EXPECT_EQ(b.second[5], 1.0);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(b.first[k], 0.0);
  // A full-circle laser: the circle, no radii.
  FeatureExtractor::Params full = p;
  full.sensors[0].max_area = 3.14159265358979323846 * 100.0;
  EXPECT_NEAR(FeatureExtractor(full).featureBounds().second[0], 16.0 * 2.0 * 3.14159265358979323846 * 10.0, 1e-9);

  fx.addLaser("laser", 1.0, geometryReading(0.5));
  fx.addLaser("laser", 1.1, geometryReading(0.7));
  const Observation o = fx.observe(1.1);
  EXPECT_DOUBLE_EQ(o.values[0], 12.0);
  EXPECT_DOUBLE_EQ(o.values[1], 0.6);
  EXPECT_DOUBLE_EQ(o.values[2], 1.2);
  EXPECT_DOUBLE_EQ(o.values[3], 0.4);
  EXPECT_DOUBLE_EQ(o.values[4], 0.3);
  EXPECT_DOUBLE_EQ(o.values[5], 0.25);

  // Sonars keep their own keys.
  for (const char* key : {"perimeter", "elongation", "centroid_distance", "jump_mean", "jump_std", "capped_ratio"}) {
    FeatureExtractor::Params q = twoSensors();
    q.features = {std::string("sonar_") + key};
    EXPECT_NE(q.validate().find("unknown feature"), std::string::npos) << key;
  }
}

TEST(FeatureExtractor, ShapelessScansLeaveTheShapeWindowsAndAreCounted) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"laser_elongation", "laser_jump_mean", "laser_centroid_distance"};
  FeatureExtractor fx(p);
  ASSERT_TRUE(fx.ok()) << fx.error();
  fx.addLaser("laser", 1.0, geometryReading(0.2));
  fx.addLaser("laser", 1.1, geometryReading(0.0, false));  // a polygon without area
  fx.addLaser("laser", 1.2, geometryReading(0.8));
  Observation o = fx.observe(1.2);
  // Three usable scans: the sensor is ok and jump_mean present; its shape windows hold two,
  // fewer than min_count 3: missing, never a value made up from the shapeless scan.
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kOk);
  EXPECT_TRUE(o.missing[0] && o.missing[2]);
  EXPECT_TRUE(std::isnan(o.values[0]) && std::isnan(o.values[2]));
  EXPECT_FALSE(o.missing[1]);
  EXPECT_DOUBLE_EQ(o.values[1], 0.4);
  EXPECT_EQ(fx.counters().sensors[0].shape_undefined, 1u);
  EXPECT_EQ(fx.counters().sensors[0].usable, 3u);
  fx.addLaser("laser", 1.3, geometryReading(0.5));
  o = fx.observe(1.3);
  EXPECT_FALSE(o.missing[0]);
  EXPECT_DOUBLE_EQ(o.values[0], 0.5);  // (0.2 + 0.8 + 0.5) / 3
  EXPECT_DOUBLE_EQ(o.values[2], 1.0);
  // Sonar readings never define a shape and are not counted as shapeless.
  fx.addSonar("sonar", 1.3, reading(1.0));
  EXPECT_EQ(fx.counters().sensors[1].shape_undefined, 0u);
}

TEST(FeatureExtractor, InvalidParamsSayWhatIsWrong) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"sonar_discontinuity_ratio"};
  EXPECT_NE(p.validate().find("unknown feature"), std::string::npos);
  p.features = {"radar_area_mean"};
  EXPECT_NE(p.validate(), "");
  p.features = {"laser_area_mean", "laser_area_mean"};
  EXPECT_NE(p.validate().find("duplicate"), std::string::npos);
  p = twoSensors();
  p.sensors[1].name = "laser";
  EXPECT_NE(p.validate().find("duplicate sensor"), std::string::npos);
  p = twoSensors();
  p.sensors[0].max_area = 0.0;
  EXPECT_NE(p.validate(), "");
  p = twoSensors();
  p.window = -1.0;
  EXPECT_NE(p.validate(), "");
  const FeatureExtractor bad(p);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.numFeatures(), 0);
  EXPECT_EQ(bad.observe(1.0).values.size(), 0);
}

TEST(StampDecimator, AboutOnePerInterval) {
  // A 40 Hz laser at 0.1 s: every fourth scan (0.075 s < 0.09 s is skipped, 0.1 s passes).
  StampDecimator d(0.1);
  std::vector<int> passed;
  for (int k = 0; k <= 40; ++k)
    if (d.pass(100.0 + 0.025 * k)) passed.push_back(k);
  std::vector<int> every_fourth;
  for (int k = 0; k <= 40; k += 4) every_fourth.push_back(k);
  EXPECT_EQ(passed, every_fourth);
  // A 10 Hz sensor with +-5 ms of stamp jitter: every message (gaps 0.09-0.11 s >= 0.09 s).
  StampDecimator ten(0.1);
  const double jitter[] = {0.0, 0.005, -0.005, 0.004, -0.004, 0.005, -0.005, 0.0};
  int n = 0;
  for (int k = 0; k < 8; ++k) n += ten.pass(200.0 + 0.1 * k + jitter[k]) ? 1 : 0;
  EXPECT_EQ(n, 8);
  // 30 Hz at 0.1 s: every third; time going back (a bag loop) passes and starts over.
  StampDecimator d30(0.1);
  EXPECT_TRUE(d30.pass(10.0));
  EXPECT_FALSE(d30.pass(10.0 + 1.0 / 30));
  EXPECT_FALSE(d30.pass(10.0 + 2.0 / 30));
  EXPECT_TRUE(d30.pass(10.0 + 3.0 / 30));
  EXPECT_TRUE(d30.pass(5.0));
  EXPECT_FALSE(d30.pass(5.05));
  EXPECT_TRUE(d30.pass(5.095));
  // interval 0: every stamp, equal ones included.
  StampDecimator all(0.0);
  EXPECT_TRUE(all.pass(1.0));
  EXPECT_TRUE(all.pass(1.0));
}

FeatureSet threeFeatures() {
  return FeatureSet{{"laser_area_mean", "laser_area_variance", "sonar_area_mean"},
                    {"m^2", "m^4", "m^2"},
                    Eigen::Vector3d(0.0, 0.0, 0.0),
                    Eigen::Vector3d(100.0, 2500.0, 25.0)};
}

TEST(SelectFeatures, AllWhenNoneNamed) {
  FeatureSet out;
  std::vector<int> idx;
  ASSERT_EQ(selectFeatures(threeFeatures(), {}, {}, {}, &out, &idx), "");
  EXPECT_EQ(out.names, threeFeatures().names);
  EXPECT_EQ(out.units, threeFeatures().units);
  EXPECT_EQ(out.upper, Eigen::Vector3d(100.0, 2500.0, 25.0));
  EXPECT_EQ(idx, (std::vector<int>{0, 1, 2}));
}

TEST(SelectFeatures, NamedInTheirOrderWithOverriddenBounds) {
  FeatureSet out;
  std::vector<int> idx;
  ASSERT_EQ(selectFeatures(threeFeatures(), {"sonar_area_mean", "laser_area_mean"}, {}, {30.0, 90.0}, &out, &idx),
            "");
  EXPECT_EQ(out.names, (std::vector<std::string>{"sonar_area_mean", "laser_area_mean"}));
  EXPECT_EQ(out.units, (std::vector<std::string>{"m^2", "m^2"}));
  EXPECT_EQ(out.lower, Eigen::Vector2d(0.0, 0.0));    // the observations' bounds
  EXPECT_EQ(out.upper, Eigen::Vector2d(30.0, 90.0));  // the overrides, one per mapped feature
  EXPECT_EQ(idx, (std::vector<int>{2, 0}));
}

TEST(SelectFeatures, Refused) {
  FeatureSet out;
  EXPECT_NE(selectFeatures(threeFeatures(), {"laser_range_mean"}, {}, {}, &out).find("'laser_range_mean' is not"),
            std::string::npos);
  // Three features mapped, two bounds given.
  EXPECT_NE(selectFeatures(threeFeatures(), {}, {0.0, 1.0}, {}, &out).find("must have 3 values"), std::string::npos);
  EXPECT_NE(selectFeatures(FeatureSet{}, {}, {}, {}, &out).find("no features"), std::string::npos);
  // A name twice: matched by name live, it would be one column offline and missing live.
  EXPECT_EQ(selectFeatures(threeFeatures(), {"laser_area_mean", "sonar_area_mean", "laser_area_mean"}, {}, {}, &out),
            "feature 'laser_area_mean' is configured twice");
  FeatureSet twice = threeFeatures();
  twice.names[1] = twice.names[0];
  EXPECT_EQ(selectFeatures(twice, {}, {}, {}, &out), "feature '" + twice.names[0] + "' is configured twice");
}

// ---- which sensors a pipeline reads (the features nodelet and the offline tool) ------------

TEST(NeededSensors, LaserOnlyFeaturesLeaveAConfiguredSonarOut) {
  FeatureExtractor::Params p = twoSensors();  // laser, sonar
  p.features = {"laser_range_std", "laser_capped_ratio", "laser_centroid_distance"};  // the shipped features
  ASSERT_EQ(p.validate(), "");
  const NeededSensors n = neededSensors(p, "laser");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kFeatures, SensorUse::kUnused}));
  EXPECT_EQ(n.slot, (std::vector<int>{0, -1}));
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{0}));
  EXPECT_EQ(n.count(), 1u);
  EXPECT_EQ(n.publish_slot, 0u);
  EXPECT_TRUE(n.needed(0));
  EXPECT_FALSE(n.needed(1));
  EXPECT_FALSE(n.needed(2));  // no such sensor
  // publish_on does not change it when it is the laser: with a timer (""), the same.
  EXPECT_EQ(neededSensors(p, "").use, n.use);
  EXPECT_EQ(neededSensors(p, "").publish_slot, 1u);  // no slot: count()
}

TEST(NeededSensors, ThePapersFourVectorNeedsBoth) {
  const FeatureExtractor::Params p;  // the paper's laser and sonar free-area mean and variance
  const NeededSensors n = neededSensors(p, "laser");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kFeatures, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{0, 1}));
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(n.publish_slot, 0u);
  EXPECT_EQ(neededSensors(p, "sonar").publish_slot, 1u);
  // One feature of a sensor is enough.
  FeatureExtractor::Params q = p;
  q.features = {"laser_area_mean", "sonar_max_range_ratio"};
  EXPECT_EQ(neededSensors(q, "laser").use, n.use);
}

TEST(NeededSensors, PublishOnASensorNoFeatureUsesIsATrigger) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"sonar_area_mean", "sonar_area_variance"};
  NeededSensors n = neededSensors(p, "laser");
  // The laser's messages make the observations: read for their stamps, no free area.
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kTrigger, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{0, 1}));
  EXPECT_EQ(n.publish_slot, 0u);
  // With a timer (publish_rate > 0) nothing triggers: the laser is not read at all.
  n = neededSensors(p, "");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kUnused, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{-1, 0}));
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{1}));
  EXPECT_EQ(n.publish_slot, 1u);

  // Slots follow the configuration order of the needed sensors; sensor names that prefix each
  // other resolve as validate() resolves them; a name that resolves to nothing is skipped.
  p.sensors.push_back({"laser_rear", SensorKind::kLaser, 1.0, 20.0, 200.0});
  p.features = {"laser_rear_area_mean", "nothing_area_mean"};
  n = neededSensors(p, "sonar");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kUnused, SensorUse::kTrigger, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{-1, 0, 1}));
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{1, 2}));
  EXPECT_EQ(n.publish_slot, 0u);
  EXPECT_STREQ(toString(SensorUse::kUnused), "unused");
  EXPECT_STREQ(toString(SensorUse::kTrigger), "trigger");
  EXPECT_STREQ(toString(SensorUse::kFeatures), "features");
  EXPECT_STREQ(toString(AddStatus::kUnusedSensor), "unused_sensor");
}

TEST(NeededSensors, AScanNeverWaitsForASensorLeftOut) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"laser_area_mean"};
  const NeededSensors n = neededSensors(p, "laser");
  StampSync::Params sp;
  sp.slop = 0.05;
  sp.wall_timeout = 0.0;
  std::vector<StampSync::Released> out;
  // Over both sensors (before): the scan waits for a sonar reading stamped at or after it.
  StampSync both(sp, 2, 0);
  both.add(0, 10.0, 0.0, reading(1.0), &out);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(both.pending(), 1u);
  // Over the needed sensors only: released at once.
  StampSync needed(sp, n.count(), n.publish_slot);
  needed.add(static_cast<std::size_t>(n.slot[0]), 10.0, 0.0, reading(1.0), &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(n.sensor[out[0].sensor], 0u);
  EXPECT_DOUBLE_EQ(out[0].stamp, 10.0);
  EXPECT_FALSE(out[0].late);
  EXPECT_EQ(needed.pending(), 0u);
}

TEST(FeatureExtractor, StampsOnlyForATriggerWithoutFeatures) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"sonar_area_mean"};
  FeatureExtractor fx(p);
  ASSERT_TRUE(fx.ok()) << fx.error();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(fx.addSonar("sonar", 10.0 + 0.1 * i, reading(2.0 + i)), AddStatus::kAdded);
    EXPECT_EQ(fx.addStamp("laser", 10.05 + 0.1 * i), AddStatus::kAdded);
  }
  Observation o = fx.observe(10.3);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kOk);  // three stamps in the window: reporting
  EXPECT_EQ(o.sensor_status[1], SensorStatus::kOk);
  EXPECT_DOUBLE_EQ(o.values[0], 3.0);  // (2 + 3 + 4) / 3
  EXPECT_EQ(fx.addStamp("laser", 10.05 + 0.1 * 2), AddStatus::kDuplicate);
  EXPECT_EQ(fx.addStamp("laser", 10.0), AddStatus::kOutOfOrder);
  EXPECT_EQ(fx.addStamp("laser", std::nan("")), AddStatus::kBadStamp);
  EXPECT_EQ(fx.addStamp("sonar", 10.4), AddStatus::kWrongKind);  // a sensor with features needs its readings
  EXPECT_EQ(fx.addStamp("rear", 10.4), AddStatus::kUnknownSensor);
  const SensorCounters& laser = fx.counters().sensors[0];
  EXPECT_EQ(laser.messages, 6u);
  EXPECT_EQ(laser.usable + laser.unusable, 0u);  // no reading to judge
  EXPECT_EQ(laser.ranges.total, 0u);
  EXPECT_EQ(laser.duplicate, 1u);
  EXPECT_EQ(laser.out_of_order, 1u);
  EXPECT_EQ(laser.bad_stamp, 1u);
  EXPECT_EQ(fx.counters().sensors[1].wrong_kind, 1u);
  // Its timeout applies: silent for longer than 1 s, timed out.
  EXPECT_EQ(fx.observe(11.4).sensor_status[0], SensorStatus::kTimedOut);
  // Time going back on its stamps resets every window, as a reading's would.
  EXPECT_EQ(fx.addStamp("laser", 2.0), AddStatus::kTimeReset);
  o = fx.observe(2.0);
  EXPECT_EQ(o.sensor_status[1], SensorStatus::kNeverSeen);
  EXPECT_TRUE(o.missing[0]);
  EXPECT_EQ(fx.counters().time_resets, 1u);
}

TEST(FeatureExtractor, AddMessageTakesWhatTheSensorsConfigurationSays) {
  FeatureExtractor::Params p = twoSensors();
  p.features = {"sonar_area_mean"};  // the laser (sensor 0) has no features of its own
  FeatureExtractor fx(p);
  ASSERT_TRUE(fx.ok()) << fx.error();
  FreeAreaReading unusable = reading(50.0);
  unusable.usable = false;
  for (int i = 0; i < 3; ++i) {
    // The sonar's reading goes into its window; the laser's is not looked at (an unusable one
    // is not counted as unusable), its stamp counts.
    EXPECT_EQ(fx.addMessage(1, 10.0 + 0.1 * i, reading(2.0 + i)), AddStatus::kAdded);
    EXPECT_EQ(fx.addMessage(0, 10.05 + 0.1 * i, unusable), AddStatus::kAdded);
  }
  const Observation o = fx.observe(10.3);
  EXPECT_EQ(o.sensor_status[0], SensorStatus::kOk);
  EXPECT_DOUBLE_EQ(o.values[0], 3.0);  // (2 + 3 + 4) / 3
  EXPECT_EQ(fx.counters().sensors[0].messages, 3u);
  EXPECT_EQ(fx.counters().sensors[0].unusable, 0u);
  EXPECT_EQ(fx.counters().sensors[1].usable, 3u);
  // An unusable reading of a sensor with features is judged as addSonar judges it.
  EXPECT_EQ(fx.addMessage(1, 10.35, unusable), AddStatus::kUnusable);
  EXPECT_EQ(fx.counters().sensors[1].unusable, 1u);
  // Stamps are checked as everywhere; an index past the configured sensors is unknown.
  EXPECT_EQ(fx.addMessage(0, 10.25, reading(1.0)), AddStatus::kDuplicate);
  EXPECT_EQ(fx.addMessage(2, 10.4, reading(1.0)), AddStatus::kUnknownSensor);
  EXPECT_EQ(fx.counters().unknown_sensor, 1u);
}

TEST(NeededSensors, SlotsInConfigurationOrderAndThePublishSlot) {
  FeatureExtractor::Params p = twoSensors();
  SensorConfig rear = p.sensors[1];
  rear.name = "rear";
  p.sensors.push_back(rear);  // laser 0, sonar 1, rear 2
  p.features = {"rear_area_mean"};
  // publish_on the laser, which no feature uses: laser a trigger (slot 0), sonar unused, rear slot 1.
  NeededSensors n = neededSensors(p, "laser");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kTrigger, SensorUse::kUnused, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{0, -1, 1}));
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{0, 2}));
  EXPECT_EQ(n.publish_slot, 0u);
  // publish_on rear, which has features: no trigger; rear is the only slot and publishes.
  n = neededSensors(p, "rear");
  EXPECT_EQ(n.use, (std::vector<SensorUse>{SensorUse::kUnused, SensorUse::kUnused, SensorUse::kFeatures}));
  EXPECT_EQ(n.slot, (std::vector<int>{-1, -1, 0}));
  EXPECT_EQ(n.publish_slot, 0u);
  // A timer publishes (publish_on ""): no trigger, publish_slot past the slots.
  n = neededSensors(p, "");
  EXPECT_EQ(n.sensor, (std::vector<std::size_t>{2}));
  EXPECT_EQ(n.publish_slot, 1u);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

// Inputs the fuzz targets (fuzz/, scripts/fuzz.sh) found to break a guarantee, minimised and
// written out by hand, each with the failure it caused before its fix. See fuzz/README.md.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <gtest/gtest.h>

#include "topo_em/core/carmen.h"
#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/em.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/topo_map.h"
#include "topo_em/io/carmen_file.h"
#include "topo_em/io/map_file.h"

namespace topo_em {
namespace {

constexpr double kPi = 3.14159265358979323846;

core::SonarTransducer cone(double x, double y, double yaw, double aperture, double max_range) {
  return {x, y, yaw, aperture, 0.1, max_range};
}

// fuzz_features: one transducer of a ring configured at y = -1.8e308 (finite, so validate()
// passed) made sectorUnion size its tolerances for that distance (1e298 m): every boundary piece
// of the other cones fell below the minimum piece length and maxArea() came out 0.
TEST(FuzzRegressions, FarAwayConeDoesNotEraseTheOthers) {
  std::vector<core::SonarTransducer> ring;
  for (int k = 0; k < 8; ++k) {
    const double yaw = -kPi / 2 + k * kPi / 7;
    ring.push_back(cone(0.15 * std::cos(yaw), 0.15 * std::sin(yaw), yaw, 0.26, 5.0));
  }
  const std::vector<double> radii(ring.size(), 5.0);
  const double ring_area = core::sectorUnion(ring, radii).area;
  ASSERT_GT(ring_area, 10.0);  // eight 15-degree cones of 5 m, overlapping near the robot

  std::vector<core::SonarTransducer> with_outlier = ring;
  with_outlier.push_back(cone(0.0, -std::numeric_limits<double>::max(), 0.3, 0.5, 2.0));
  std::vector<double> radii2 = radii;
  radii2.push_back(2.0);
  // The outlier's sector is disjoint from the ring: 0.5 r^2 aperture = 1 m^2 more.
  const core::SectorUnion u = core::sectorUnion(with_outlier, radii2);
  EXPECT_NEAR(u.area, ring_area + 1.0, 1e-9 * ring_area);

  core::SonarFreeAreaCalculator::Params p;
  p.transducers = with_outlier;
  ASSERT_EQ(p.validate(), "");
  EXPECT_NEAR(core::SonarFreeAreaCalculator(p).maxArea(), u.area, 1e-12 * u.area);
}

// fuzz_features, after the first fix: two cones of 3.5 m whose apexes sit at y = 2.8e238, 6.5e224 m
// apart. Boxes compared in robot coordinates (where adding 3.5 m to 2.8e238 changes nothing)
// with a slack sized by that position made them one group, traced with a tolerance sized by
// their distance: maxArea() 0, while a reading with one of them dropped had 8.9 m^2.
TEST(FuzzRegressions, ConesFarFromTheRobotButApartFromEachOther) {
  const core::SonarTransducer a = cone(-0.056862745098039236, 2.8396262443942351e+238, -0.7960784313725497,
                                       1.4180392156862744, 3.5450980392156861);
  core::SonarTransducer b = a;
  b.y = 2.8396262443943004e+238;
  const double one = 0.5 * a.max_range * a.max_range * a.aperture;
  EXPECT_NEAR(core::sectorUnion({a, b}, {a.max_range, b.max_range}).area, 2.0 * one, 1e-9 * one);
  EXPECT_NEAR(core::sectorUnion({a, b}, {a.max_range, 0.0}).area, one, 1e-9 * one);
  // At the two ends of the double range: d overflows, each cone stands alone.
  const core::SonarTransducer lo = cone(-1.7e308, 0.0, 0.0, 1.0, 2.0), hi = cone(1.7e308, 0.0, 0.0, 1.0, 2.0);
  EXPECT_NEAR(core::sectorUnion({lo, hi}, {2.0, 2.0}).area, 4.0, 1e-12);
  // Third run: x = -1.8e308 and y = +1.8e308. d is finite on each axis, but |d.x| + |d.y| was
  // +Inf, so the slack was too: the two were grouped, traced at an infinite scale, and lost.
  const core::SonarTransducer left = cone(-1.7976931348623157e308, -0.45, 0.0, 1.0, 2.0);
  const core::SonarTransducer top = cone(-0.45, 1.7976931348623157e308, 0.0, 1.0, 2.0);
  EXPECT_NEAR(core::sectorUnion({left, top}, {2.0, 2.0}).area, 4.0, 1e-12);
}

// fuzz_features, fourth run: a cone of max_range 3.4e38 m (then the limit) and aperture 2.2e-308
// in a ring of ordinary cones: the group's tolerances, 1e-10 of its largest cone, were 3e28 m
// and maxArea() came out 0 while a reading had 36 m^2. Sonar ranges are now limited to 1 km.
TEST(FuzzRegressions, OneGiantConeDoesNotEraseTheRing) {
  core::SonarFreeAreaCalculator::Params p;
  p.transducers = {cone(0.28, 0.28, -6.32, 2.2250738585072014e-308, 3.4028234663852886e+38),
                   cone(0.32, 0.32, 4.53, 2.6352941176470588, 6.5882352941176467)};
  EXPECT_NE(p.validate(), "");
  p.transducers[0].max_range = 1000.0;
  EXPECT_EQ(p.validate(), "");
  const double ordinary = 0.5 * 6.5882352941176467 * 6.5882352941176467 * 2.6352941176470588;
  EXPECT_NEAR(core::SonarFreeAreaCalculator(p).maxArea(), ordinary, 1e-6 * ordinary);  // the sliver adds ~1e-302
  // Unvalidated, the giant cone is skipped, not allowed to blur the other.
  EXPECT_NEAR(core::sectorUnion({cone(0.28, 0.28, -6.32, 1e-3, 3.4e38), p.transducers[1]}, {3.4e38, 6.5882352941176467}).area,
              ordinary, 1e-9 * ordinary);
}

// Found while fixing the case above (same code path, not by the fuzzer): a finite but huge yaw
// lost the aperture to rounding (yaw - a/2 + a == yaw - a/2), giving a zero-area sector, and
// angleFrom() then added 2 pi to reach 1e300, forever, for two overlapping such cones.
TEST(FuzzRegressions, HugeYawIsReducedNotRounded) {
  const std::vector<core::SonarTransducer> one = {cone(0.0, 0.0, 1e300, 0.5, 2.0)};
  EXPECT_NEAR(core::sectorUnion(one, {2.0}).area, 1.0, 1e-12);  // 0.5 * 2^2 * 0.5
  const std::vector<core::SonarTransducer> two = {cone(0.0, 0.0, 1e300, 0.5, 2.0), cone(0.0, 0.0, 1e300, 0.5, 1.0)};
  EXPECT_NEAR(core::sectorUnion(two, {2.0, 1.0}).area, 1.0, 1e-9);  // the smaller cone is inside
}

// fuzz_features: a transducer max_range of 2.5e206 m passed validate(); r^2 overflowed and
// maxArea() (the sonar features' upper bound) was +Inf. (The limit is now 1 km, see below.)
TEST(FuzzRegressions, SonarRangeBeyondFloatIsRefused) {
  core::SonarFreeAreaCalculator::Params p;
  p.transducers = {cone(0.0, 0.0, 0.0, 0.5, 2.5e206)};
  EXPECT_NE(p.validate(), "");
  // Unvalidated (the offline tool builds CARMEN rings from the log without validate()): the
  // absurd cone adds nothing instead of an infinite area.
  const core::SonarFreeAreaCalculator calc(p);
  EXPECT_EQ(calc.maxArea(), 0.0);
  const core::SonarFreeArea r = calc.compute({std::numeric_limits<double>::infinity()});
  EXPECT_TRUE(std::isfinite(r.area));
  EXPECT_TRUE(std::isfinite(r.perimeter));
}

// Same overflow on the laser side (found by review of the fix above, reachable from a log): a
// ROBOTLASER1 line whose maximum_range is 1e300 made every no-return beam count at 1e300 m and
// the free area +Inf. Such a scan is now refused as kBadRangeLimits, and so is the cap.
TEST(FuzzRegressions, LaserRangeMaxBeyondFloatIsBadRangeLimits) {
  std::string line = "ROBOTLASER1 0 -1.5708 3.1416 0.2618 1e300 0.01 0 12 2.0";
  for (int k = 0; k < 11; ++k) line += " 1e300";
  line += " 0 0 0 0 0 0 0 0 0 0 0 0 1105.4 host 1105.41";
  const core::CarmenParseResult r = core::parseCarmenLine(line);
  ASSERT_TRUE(r.ok) << r.error;
  core::CarmenScan scan;
  core::toScanView(std::get<core::CarmenLaser>(r.record), 0.0, 80.0, &scan);
  ASSERT_EQ(scan.view.size, 12u);
  const core::LaserFreeArea reading = core::LaserFreeAreaCalculator().compute(scan.view);
  EXPECT_FALSE(reading.usable);
  EXPECT_EQ(reading.geometry, core::ScanGeometryStatus::kBadRangeLimits);
  EXPECT_EQ(reading.area, 0.0);
  EXPECT_EQ(reading.counts.dropped, 12u);

  core::LaserFreeAreaCalculator::Params p;
  p.max_range = 1e300;
  EXPECT_NE(p.validate(), "");
  p.max_range = 80.0;
  EXPECT_EQ(p.validate(), "");
}

const char* const kMapHead =
    "format: topo_em_map\nversion: 1\nfeature_names: []\nfeature_units: []\n";
const char* const kMapTail =
    "stamp: 0\n"
    "report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: false}\n"
    "states: []\ntransitions: []\n";

// fuzz_map_file: an entropy_mode holding the byte 0xCC (not UTF-8) was accepted; mapToYaml wrote
// U+FFFD in its place, so the saved map read back different from the one saved.
TEST(FuzzRegressions, MapStringsMustBeUtf8) {
  core::TopoMap map;
  std::string error;
  EXPECT_FALSE(io::mapFromYaml(std::string(kMapHead) + "entropy_mode: normali\xcc" "ed\n" + kMapTail, &map, &error));
  EXPECT_NE(error.find("entropy_mode: is not valid UTF-8"), std::string::npos) << error;
  // Surrogates and overlong forms are not UTF-8 either; real multi-byte text is.
  EXPECT_FALSE(io::mapFromYaml(std::string(kMapHead) + "entropy_mode: \"\xed\xa0\x80\"\n" + kMapTail, &map, &error));
  EXPECT_FALSE(io::mapFromYaml(std::string(kMapHead) + "entropy_mode: \"\xc0\xaf\"\n" + kMapTail, &map, &error));
  ASSERT_TRUE(io::mapFromYaml(std::string(kMapHead) + "entropy_mode: \"caf\xc3\xa9 \xf0\x9f\x97\xba\"\n" + kMapTail,
                              &map, &error))
      << error;
  core::TopoMap back;
  ASSERT_TRUE(io::mapFromYaml(io::mapToYaml(map), &back, &error)) << error;
  EXPECT_EQ(back.entropy_mode, "caf\xc3\xa9 \xf0\x9f\x97\xba");

  // The writer's side: a name that would not read back is refused, not saved garbled.
  map.feature_names = {"laser_\xff"};
  map.feature_units = {"m^2"};
  map.states.clear();
  const std::string path = ::testing::TempDir() + "/fuzz_regression_map.yaml";
  EXPECT_FALSE(io::saveMap(map, path, &error));
  EXPECT_NE(error.find("UTF-8"), std::string::npos) << error;
}

// Found by review of what fuzz_map_file reaches (a state of a zero-feature map): the covariance
// symmetry check took maxCoeff() of a 0 x 0 matrix, an assertion failure in Eigen (undefined
// behaviour with NDEBUG).
TEST(FuzzRegressions, ZeroFeatureStateDoesNotTouchAnEmptyMatrix) {
  const std::string text = std::string(kMapHead) + "entropy_mode: normalized\n" +
                           "stamp: 0\n"
                           "report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: false}\n"
                           "states:\n  - {id: 0, weight: 1, observation_count: 1, entropy: 0, mean: [], covariance: []}\n"
                           "transitions: []\n";
  core::TopoMap map;
  std::string error;
  ASSERT_TRUE(io::mapFromYaml(text, &map, &error)) << error;
  ASSERT_EQ(map.numStates(), 1);
  EXPECT_EQ(map.states[0].covariance.size(), 0);
}

// fuzz_carmen_line: a NUL byte in a line. gzgets() returns a C string, so the reader lost the
// rest of that line and glued the next line onto it: here both PARAMs became one
// ("a" = "1 host 0PARAM b"), with one line counted instead of two.
TEST(FuzzRegressions, CarmenNulByteStaysInItsLine) {
  const std::string path = ::testing::TempDir() + "/fuzz_regression_nul.log";
  const char text[] = "PARAM a 1 host 0\0x\nPARAM b 2 host 0\n";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(std::fwrite(text, 1, sizeof(text) - 1, f), sizeof(text) - 1);
  ASSERT_EQ(std::fclose(f), 0);
  io::CarmenLog log;
  std::string error;
  ASSERT_TRUE(io::readCarmenLog(path, &log, &error)) << error;
  ::unlink(path.c_str());
  EXPECT_EQ(log.lines, 2u);
  ASSERT_EQ(log.errors.size(), 1u);  // "0\0x" is not a timestamp: line 1 is malformed
  EXPECT_EQ(log.errors[0].first, 1u);
  ASSERT_EQ(log.params.size(), 1u);
  EXPECT_EQ(log.params.at("b"), "2");
}

// --- fuzz_dynamic_em ---------------------------------------------------------------------------

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMax = std::numeric_limits<double>::max();

// What fuzz_dynamic_em asserts of every map: valid, finite, SPD in feature units.
void expectUsableMap(const core::DynamicEm& em) {
  const core::TopoMap map = em.map();
  EXPECT_EQ(map.validate(), "");
  for (const core::MapState& s : map.states) {
    EXPECT_TRUE(s.mean.allFinite()) << "state " << s.id;
    EXPECT_TRUE(s.covariance.allFinite()) << "state " << s.id;
    EXPECT_EQ(Eigen::LLT<Eigen::MatrixXd>(s.covariance).info(), Eigen::Success) << "state " << s.id;
    EXPECT_TRUE(std::isfinite(s.entropy) && std::isfinite(s.observation_count)) << "state " << s.id;
  }
}

core::DynamicEmParams fuzzParams(double lower, double upper0, double upper1) {
  core::DynamicEmParams p;
  p.feature_lower = Eigen::Vector2d(lower, lower);
  p.feature_upper = Eigen::Vector2d(upper0, upper1);
  p.em.max_iterations = 30;
  p.em.delta_threshold = 0.0010002288853284504;
  p.em.resolution_fraction = 0.0010004559395742731;
  return p;
}

// responsibilities_sum_to_2: the map's two states share mean and variance along feature 1, and
// the observation (Inf, -4.46e43) has only feature 1 (Inf is missing). Both log-densities were
// ~-4e83, logSumExp absorbed log 2 in rounding and exp(logp - lse) gave (1, 1). Both states are
// equally far from it, so the posterior is the prior.
TEST(FuzzRegressions, ResponsibilitiesOfAFarObservationSumToOne) {
  core::Mixture mix;
  mix.weights = Eigen::Vector2d(0.46925803724001774, 0.53074196275998231);
  mix.means = {Eigen::Vector2d(12.785325992736645, 0.0), Eigen::Vector2d(77.239415334120224, 0.0)};
  const Eigen::Matrix2d r = Eigen::Vector2d(869.34117781544444, 2499.6635361556127).asDiagonal();
  mix.covariances = {r, r};
  const Eigen::VectorXd w = core::ExpectationMaximization::responsibilities(mix, Eigen::Vector2d(kInf, -4.4601490578792419e+43));
  ASSERT_EQ(w.size(), 2);
  EXPECT_NEAR(w.sum(), 1.0, 1e-15);
  EXPECT_NEAR(w[0], mix.weights[0], 1e-15);
  EXPECT_NEAR(w[1], mix.weights[1], 1e-15);
}

// zero_covariance (37 bytes): M = 1, bounds [-0, 1e300], resolution_fraction 2.2e-308, both
// accepted by validate(); one stored observation (-1e9), so its state's covariance is the floor,
// in standardised units (2.2e-308)^2, which underflowed to 0: the covariance was exactly 0 in
// feature units too, and map().validate() failed.
// Such a floor is refused now (em.h kMinResolutionFraction derives the bound), and so are
// bounds beyond 1e100. At the limits that remain, the floor is a normal double in feature units.
TEST(FuzzRegressions, CovarianceFloorCannotUnderflow) {
  core::DynamicEmParams p;
  p.feature_lower = Eigen::VectorXd::Constant(1, -0.0);
  p.feature_upper = Eigen::VectorXd::Constant(1, 1e300);
  p.em.max_iterations = 1;
  p.em.stability_window = 4;
  p.em.delta_threshold = 1e-9;
  p.em.resolution_fraction = 2.2250738585072014e-308;
  p.em.min_state_mass = 1e-300;
  p.em.use_complete_fast_path = false;
  p.max_states = 2;
  p.entropy_threshold = 1e9;
  p.new_state_init = core::NewStateInit::Uniform;
  p.penalty_factor = 3.1415926535897931;
  p.oscillation_interval = 2;
  p.oscillation_threshold = 0;
  p.max_outer_steps = 1;
  p.lineage_min_fraction = 1e-300;
  p.store_capacity = 2;
  p.min_observations = 1;
  p.seed = 114581206242164736u;
  EXPECT_NE(p.validate().find("resolution_fraction"), std::string::npos) << p.validate();
  EXPECT_NE(p.validate().find("feature bounds"), std::string::npos) << p.validate();
  // EM on its own, given that floor: refused too, the initial mixture comes back as it was.
  {
    const core::EmData data(Eigen::MatrixXd::Constant(1, 1, -1e9), p.feature_lower, p.feature_upper);
    const core::Mixture init =
        core::ExpectationMaximization::paperInitialisation(1, p.feature_lower, p.feature_upper, data, p.seed);
    const core::EmResult r = core::ExpectationMaximization(p.em).fit(data, init);
    EXPECT_EQ(r.mixture.validate(), "");
    EXPECT_EQ(r.report.iterations, 0);
  }
  // The smallest fraction, with the widest and the narrowest bounds allowed: one observation
  // (constant data: scale = half the span), so the covariance is exactly the floor^2.
  p.em.resolution_fraction = core::kMinResolutionFraction;
  for (const double span : {2.0 * core::kMaxFeatureMagnitude, core::kMinFeatureSpan}) {
    const double lo = span > 1.0 ? -core::kMaxFeatureMagnitude : 0.0;
    p.feature_lower[0] = lo;
    p.feature_upper[0] = lo + span;
    ASSERT_EQ(p.validate(), "");
    core::DynamicEm em(p);
    em.addObservation(Eigen::VectorXd::Constant(1, lo + 0.25 * span), 0.0);
    ASSERT_TRUE(em.refit().fitted);
    expectUsableMap(em);
    const double floor = core::kMinResolutionFraction * 0.5 * span;
    ASSERT_EQ(em.map().numStates(), 1);
    EXPECT_NEAR(em.map().states[0].covariance(0, 0), floor * floor, 1e-9 * floor * floor) << "span " << span;
  }
}

// nan_mean_from_dbl_max_rows: two rows of (-1.8e308, -1.8e308) (finite, so stored) among a few
// ordinary ones: EmData's sum of feature values overflowed to -Inf, the centre was -Inf and the
// state mean NaN. Values that far outside the bounds are treated as missing now (counted).
TEST(FuzzRegressions, DblMaxRowsDoNotMakeNanMeans) {
  core::DynamicEmParams p = fuzzParams(0.0015259021896696368, 99.994796398870847, 99.994796398870847);
  p.em.min_state_mass = 0.0025940337224383916;
  p.max_states = 2;
  p.entropy_mode = core::EntropyMode::Paper;
  p.entropy_threshold = -0.15259021896696423;
  p.new_state_init = core::NewStateInit::Uniform;
  p.penalty_factor = 6.2920874341954676;
  p.oscillation_interval = 1;
  p.oscillation_threshold = 0;
  p.max_outer_steps = 1;
  p.lineage_min_fraction = 0.0030518043793392844;
  p.store_capacity = 160;
  p.min_observations = 1;
  p.seed = 9305563435974197705u;
  ASSERT_EQ(p.validate(), "");
  core::DynamicEm em(p);
  const std::vector<Eigen::Vector2d> rows = {
      {kNaN, kInf}, {kInf, -4.8682296316415328e+33}, {1e-300, -999.54222934309905}, {-kMax, -kMax},
      {-kMax, -kMax}, {320.33264667734807, 562.52384222171349}, {3.1415926535897931, 1000.0}};
  for (std::size_t i = 0; i < rows.size(); ++i) em.addObservation(rows[i], 0.1 * static_cast<double>(i));
  ASSERT_TRUE(em.refit().fitted);
  expectUsableMap(em);
  EXPECT_EQ(em.storeSize(), 3u);          // the other rows have nothing usable left
  EXPECT_EQ(em.outOfRangeValues(), 5u);   // -4.9e33 and the four -1.8e308
  EXPECT_EQ(em.nonFiniteValues(), 2u);
}

// nan_mean_from_dbl_max_rows_2: in the second refit (after setMap() of the first map, as the
// fuzzer did) feature 1 held -1.8e308 and -1e300 besides 2.5e299 and 9.3e284: the sum of its
// values overflowed to -Inf, the centre was -Inf and the state mean NaN. (Without the -1e300
// the sum stays finite, the squared deviations overflow instead, the scale falls back to the
// half width and the state sits at -1e307: finite, and as wrong.) All four are unusable now.
TEST(FuzzRegressions, HugeValuesInOneFeatureDoNotMakeNanMeans) {
  core::DynamicEmParams p = fuzzParams(0.0015259021896696368, 99.994796398870847, 99.994796398870847);
  p.em.min_state_mass = 0.0;
  p.initial_states = 1;
  p.max_states = 5;
  p.penalty_factor = 1.0000000000000001e-09;
  p.oscillation_interval = 1;
  p.oscillation_threshold = 2;
  p.max_outer_steps = 1;
  p.lineage_min_fraction = 0.00051880674448767834;
  p.store_capacity = 209;
  p.min_observations = 6;
  p.seed = 3105514491892727967u;
  ASSERT_EQ(p.validate(), "");
  core::DynamicEm em(p);
  const std::vector<Eigen::Vector2d> first = {
      {382.83360036621639, 562.52384222171349}, {0.0, 562.52384222171349}, {-998.99290455481798, 453.17769130998704},
      {867.2159914549477, 562.52384222171349}, {-996.91767757686728, 109.3919279774168}, {-999.48119325551227, kNaN}};
  for (const Eigen::Vector2d& r : first) em.addObservation(r, 0.0);
  ASSERT_TRUE(em.refit().fitted);
  expectUsableMap(em);
  ASSERT_EQ(em.setMap(em.map()), "");
  const std::vector<Eigen::Vector2d> second = {
      {593.77431906614788, 570.33646143282203}, {-812.49713893339435, -kMax}, {kInf, 9.2948219139624515e+284},
      {kNaN, -997.0702677958343}, {-812.49713893339435, 2.5114111240133818e+299}, {kInf, -993.25551232166015},
      {kNaN, -994.99504081788359}, {-812.49713893339435, -999.51171129930572}, {-812.49713893339435, -6.1569358309609523e-289},
      {kInf, -993.43862058442051}, {-585.93118181124589, 1e-9}, {kNaN, -1e300}};
  for (const Eigen::Vector2d& r : second) em.addObservation(r, 1.0);
  ASSERT_TRUE(em.refit().fitted);
  expectUsableMap(em);
  EXPECT_EQ(em.outOfRangeValues(), 4u);  // -1.8e308, 9.3e284, 2.5e299, -1e300
  // Every value used lies in [-1000, 1000]: so do the state means.
  for (const core::MapState& s : em.map().states) EXPECT_LE(s.mean.cwiseAbs().maxCoeff(), 1000.0) << "state " << s.id;
}

// max_states_not_enforced_after_setParams: a map of 2 states, then setParams() lowering
// max_states from 5 to 1: the next refit() kept 2 states (the cap only stopped additions).
TEST(FuzzRegressions, LoweredMaxStatesIsEnforcedByTheNextRefit) {
  core::DynamicEmParams p = fuzzParams(0.0015259021896696368, 115.62001919584957, 99.994796398870847);
  p.max_states = 5;
  p.entropy_threshold = 2.0;  // states of >= e^2 = 7.4 observations (the two places have 10 and 9)
  p.max_outer_steps = 8;
  ASSERT_EQ(p.validate(), "");
  core::DynamicEm em(p);
  const std::vector<Eigen::Vector2d> rows = {
      {20.848335668562079, 21.313888498437446}, {21.460084816226029, 16.631654637471073},
      {25.507040716156766, 16.608125824099382}, {88.55333950276534, 57.962295094523668},
      {21.413027189482648, 20.890369857747022}, {90.29447169227042, 56.221162905018588},
      {23.154159378987732, 19.149237668241938}, {92.035603881775501, 60.503406938666224},
      {24.895291568492816, 17.408105478736854}, {87.753359848127872, 58.762274749161143},
      {20.613047534845176, 21.690349512384493}, {89.494492037632952, 57.044671373027747},
      {20.542461094730108, 19.949217322879409}, {91.235624227138032, 61.303386593303699},
      {24.095311913855344, 18.208085133374325}, {92.976756416643113, 59.562254403798612},
      {19.813067880207704, 22.490329167021962}, {88.694512382995484, 57.821122214293524},
      {19.671894999977564, 16.702241077586145}};
  for (std::size_t i = 0; i < rows.size(); ++i) em.addObservation(rows[i], 0.1 * static_cast<double>(i));
  ASSERT_TRUE(em.refit().fitted);
  ASSERT_EQ(em.map().numStates(), 2);
  p.max_states = 1;
  ASSERT_EQ(em.setParams(p), "");
  const core::FitResult fit = em.refit();
  ASSERT_TRUE(fit.fitted);
  EXPECT_EQ(fit.num_states, 1);
  EXPECT_EQ(em.map().numStates(), 1);
  EXPECT_EQ(fit.max_states_removals, 1);
  expectUsableMap(em);
  // The one state left covers both places: its mean is the mean of all 19 rows.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& r : rows) mean += r;
  mean /= static_cast<double>(rows.size());
  EXPECT_LT((em.map().states[0].mean - mean).norm(), 1e-9);
}

}  // namespace
}  // namespace topo_em

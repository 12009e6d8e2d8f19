// Inputs the fuzz targets (fuzz/, scripts/fuzz.sh) found to break a guarantee, minimised and
// written out by hand, each with the failure it caused before its fix. See fuzz/README.md.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/core/carmen.h"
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

}  // namespace
}  // namespace topo_em

// Free area of laser scans and sonar rings against exact geometry.
#include "topo_em/core/free_area.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace topo_em {
namespace core {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
const float kInf = std::numeric_limits<float>::infinity();
const float kNaN = std::numeric_limits<float>::quiet_NaN();

LaserScanView view(const std::vector<float>& r, double angle_min, double inc, double range_min, double range_max) {
  LaserScanView v;
  v.angle_min = angle_min;
  v.angle_increment = inc;
  v.range_min = range_min;
  v.range_max = range_max;
  v.ranges = r.data();
  v.size = r.size();
  return v;
}

// Shoelace area of the beam end points of a 360-degree scan (all beams used).
double endpointPolygonArea(const std::vector<double>& r, double angle_min, double inc) {
  double a2 = 0.0;
  const std::size_t n = r.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1) % n;
    const double ti = angle_min + inc * static_cast<double>(i), tj = angle_min + inc * static_cast<double>(j);
    a2 += r[i] * std::cos(ti) * r[j] * std::sin(tj) - r[j] * std::cos(tj) * r[i] * std::sin(ti);
  }
  return 0.5 * a2;
}

// ---- laser ---------------------------------------------------------------------------------

TEST(LaserFreeArea, CircularRoomFromCentreIsTheInscribedPolygon) {
  const double r = 5.0;  // exact in float
  for (int n : {360, 720, 1440}) {
    std::vector<float> ranges(n, static_cast<float>(r));
    const double inc = 2.0 * kPi / n;
    const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(ranges, -kPi, inc, 0.1, 30.0));
    ASSERT_TRUE(a.usable);
    // The regular n-gon, exactly (up to double rounding).
    EXPECT_NEAR(a.area, 0.5 * n * r * r * std::sin(inc), 1e-9 * r * r);
    EXPECT_NEAR(a.perimeter, 2.0 * n * r * std::sin(kPi / n), 1e-9 * r);
    // Against pi r^2: an underestimate by the stated relative error 2 pi^2 / (3 n^2)
    // (5.1e-5 at n = 360), to within its own next-order term.
    const double rel = (kPi * r * r - a.area) / (kPi * r * r);
    EXPECT_GT(rel, 0.0);
    EXPECT_NEAR(rel, 2.0 * kPi * kPi / (3.0 * n * n), 1e-3 * 2.0 * kPi * kPi / (3.0 * n * n) + 1e-12);
    EXPECT_NEAR(a.range_mean, r, 1e-12);
    EXPECT_NEAR(a.range_std, 0.0, 1e-12);
    EXPECT_EQ(a.max_range_ratio, 0.0);
    EXPECT_GT(a.compactness, 0.9999);
    EXPECT_LE(a.compactness, 1.0);
    EXPECT_EQ(a.counts.returns, static_cast<std::size_t>(n));
  }
}

TEST(LaserFreeArea, CircularRoomOffCentre) {
  // Sensor at p inside a circle of radius R centred at the origin: beam range from the
  // ray-circle intersection. The polygon is inscribed in the circle, so the area is below
  // pi R^2 by at most the n circular segments cut off by its chords.
  const double R = 4.0, px = 1.0, py = 0.5;
  const int n = 720;
  const double inc = 2.0 * kPi / n, amin = -kPi;
  std::vector<float> ranges(n);
  std::vector<double> used(n);
  double max_chord = 0.0;
  for (int i = 0; i < n; ++i) {
    const double t = amin + inc * i;
    const double dx = std::cos(t), dy = std::sin(t);
    const double b = px * dx + py * dy;
    const double d = -b + std::sqrt(b * b - (px * px + py * py - R * R));
    ranges[i] = static_cast<float>(d);
    used[i] = ranges[i];
  }
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const double ti = amin + inc * i, tj = amin + inc * j;
    max_chord = std::max(max_chord, std::hypot(used[i] * std::cos(ti) - used[j] * std::cos(tj),
                                               used[i] * std::sin(ti) - used[j] * std::sin(tj)));
  }
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(ranges, amin, inc, 0.1, 30.0));
  ASSERT_TRUE(a.usable);
  EXPECT_NEAR(a.area, endpointPolygonArea(used, amin, inc), 1e-9);
  const double phi = 2.0 * std::asin(max_chord / (2.0 * R));
  const double bound = n * 0.5 * R * R * (phi - std::sin(phi));
  // Float ranges put vertices up to ~2.4e-7 m off the circle: 2 pi R * 2.4e-7 ~ 6e-6 m^2 more.
  EXPECT_LE(kPi * R * R - a.area, bound + 1e-5);
  EXPECT_GE(kPi * R * R - a.area, -1e-5);
}

// Area of the strip |y| <= h intersected with the disc of radius R (centre on the strip axis).
double stripDisc(double h, double R) { return 2.0 * (h * std::sqrt(R * R - h * h) + R * R * std::asin(h / R)); }

TEST(LaserFreeArea, StraightCorridor360MatchesStripDiscArea) {
  // 360-degree laser on the centreline of an endless corridor of width w, everything beyond
  // the cap R counted at R. R is chosen so the wall meets the range circle exactly on beam k:
  // then each wedge is all wall (exact: a triangle with its base on the wall) or all arc
  // (a chord: deficit 0.5 R^2 (inc - sin inc)), so the polygon's area is known exactly.
  const double w = 2.0, h = w / 2.0;
  const double inc = 0.5 * kDeg;
  const int k = 10;
  const double R = h / std::sin(k * inc);
  const int n = 720;
  std::vector<float> ranges(n);
  for (int i = 0; i < n; ++i) {
    const double s = std::abs(std::sin(-kPi + inc * i));
    ranges[i] = s < 1e-12 ? kInf : static_cast<float>(h / s);  // parallel to the walls: no return
  }
  LaserFreeAreaCalculator::Params p;
  p.max_range = R;
  const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(ranges, -kPi, inc, 0.05, 80.0));
  ASSERT_TRUE(a.usable);
  const double chords = 4.0 * k;  // two arcs (front, back), each spanning 2k increments
  const double exact_polygon = stripDisc(h, R) - chords * 0.5 * R * R * (inc - std::sin(inc));
  // Float ranges at ~11.5 m are off by up to 5e-7 m: ~1e-5 m^2 over the whole polygon.
  EXPECT_NEAR(a.area, exact_polygon, 2e-5);
  // The discretisation error against the continuous strip-disc area is that chord deficit:
  EXPECT_NEAR(stripDisc(h, R) - a.area, chords * 0.5 * R * R * (inc - std::sin(inc)), 2e-5);
  EXPECT_LT((stripDisc(h, R) - a.area) / stripDisc(h, R), 1e-4);
  EXPECT_EQ(a.max_range, R);
  // No-return beams: the 4k - 2 strictly inside the two arcs, the 4 on their ends either way.
  EXPECT_GE(a.counts.no_return, static_cast<std::size_t>(4 * k - 2));
  EXPECT_LE(a.counts.no_return, static_cast<std::size_t>(4 * k + 2));
  EXPECT_EQ(a.counts.pos_inf, 2u);
}

TEST(LaserFreeArea, StraightCorridor180IsAnOpenFan) {
  // A SICK-style 181-beam scan facing along the corridor: the fan is closed through the sensor.
  const double w = 3.0, h = w / 2.0;
  const double inc = 1.0 * kDeg;
  const int k = 5;
  const double R = h / std::sin(k * inc);
  std::vector<float> ranges(181);
  for (int i = 0; i < 181; ++i) {
    const double s = std::abs(std::sin(-0.5 * kPi + inc * i));
    ranges[i] = s < 1e-12 ? kInf : static_cast<float>(h / s);
  }
  LaserFreeAreaCalculator::Params p;
  p.max_range = R;
  const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(ranges, -0.5 * kPi, inc, 0.05, 80.0));
  ASSERT_TRUE(a.usable);
  const double chords = 2.0 * k;
  EXPECT_NEAR(a.area, 0.5 * stripDisc(h, R) - chords * 0.5 * R * R * (inc - std::sin(inc)), 2e-5);
}

TEST(LaserFreeArea, NoReturnBeamsCountAtMaxRange) {
  const int n = 360;
  const double inc = 2.0 * kPi / n;
  const double ngon80 = 0.5 * n * 80.0 * 80.0 * std::sin(inc);
  LaserFreeAreaCalculator::Params p;
  p.min_returns = 0;  // an all-no-return scan is accepted only when asked for
  {
    std::vector<float> r(n, kInf);
    const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(r, 0.0, inc, 0.1, 80.0));
    ASSERT_TRUE(a.usable);
    EXPECT_NEAR(a.area, ngon80, 1e-9 * ngon80);
    EXPECT_EQ(a.counts.pos_inf, static_cast<std::size_t>(n));
    EXPECT_EQ(a.max_range_ratio, 1.0);
  }
  {
    std::vector<float> r(n, 81.91f);  // SICK's "no return" code above range_max
    const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(r, 0.0, inc, 0.1, 80.0));
    ASSERT_TRUE(a.usable);
    EXPECT_NEAR(a.area, ngon80, 1e-9 * ngon80);
    EXPECT_EQ(a.counts.above_max, static_cast<std::size_t>(n));
  }
  {
    std::vector<float> r(n, kNaN);
    const LaserFreeArea as_no_return = LaserFreeAreaCalculator(p).compute(view(r, 0.0, inc, 0.1, 80.0));
    EXPECT_TRUE(as_no_return.usable);
    EXPECT_NEAR(as_no_return.area, ngon80, 1e-9 * ngon80);
    p.nan_is_no_return = false;
    const LaserFreeArea as_invalid = LaserFreeAreaCalculator(p).compute(view(r, 0.0, inc, 0.1, 80.0));
    EXPECT_FALSE(as_invalid.usable);
    EXPECT_EQ(as_invalid.area, 0.0);
    EXPECT_EQ(as_invalid.counts.nan, static_cast<std::size_t>(n));
    EXPECT_EQ(as_invalid.counts.dropped, static_cast<std::size_t>(n));
  }
  {
    std::vector<float> r(n, kInf);
    const LaserFreeArea blind = LaserFreeAreaCalculator().compute(view(r, 0.0, inc, 0.1, 80.0));
    EXPECT_FALSE(blind.usable);  // default min_returns = 1
  }
}

TEST(LaserFreeArea, DroppedBeamsAreBridged) {
  const int n = 360;
  const double r = 5.0, inc = 2.0 * kPi / n;
  std::vector<float> ranges(n, static_cast<float>(r));
  for (int i = 10; i < 15; ++i) ranges[i] = -kInf;  // too close (REP 117)
  for (int i = 15; i < 20; ++i) ranges[i] = 0.01f;  // below range_min
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(ranges, 0.0, inc, 0.1, 30.0));
  ASSERT_TRUE(a.usable);
  // Beams 9 and 20 are joined directly: 11 unit wedges replaced by one of 11 increments.
  const double expected = 0.5 * r * r * ((n - 11) * std::sin(inc) + std::sin(11 * inc));
  EXPECT_NEAR(a.area, expected, 1e-9);
  EXPECT_EQ(a.counts.neg_inf, 5u);
  EXPECT_EQ(a.counts.below_min, 5u);
  EXPECT_EQ(a.counts.dropped, 10u);
  EXPECT_EQ(a.counts.used(), static_cast<std::size_t>(n - 10));
}

TEST(LaserFreeArea, GapWiderThanPiClosesThroughTheSensor) {
  // Only beams over [0, 90] degrees of a 360-degree scan: the 270-degree closing gap would
  // give a negative triangle; the polygon goes through the origin instead.
  const int n = 360;
  const double r = 2.0, inc = 2.0 * kPi / n;
  std::vector<float> ranges(n, -kInf);
  for (int i = 0; i <= 90; ++i) ranges[i] = static_cast<float>(r);
  LaserFreeAreaCalculator::Params p;
  p.min_valid_fraction = 0.2;
  const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(ranges, 0.0, inc, 0.1, 30.0));
  ASSERT_TRUE(a.usable);
  EXPECT_NEAR(a.area, 90 * 0.5 * r * r * std::sin(inc), 1e-12);
  EXPECT_NEAR(a.perimeter, 90 * 2.0 * r * std::sin(0.5 * inc) + 2.0 * r, 1e-12);
}

TEST(LaserFreeArea, PerReadingScalars) {
  std::vector<float> ranges = {1.f, 2.f, 3.f, kInf, 1.f, 3.f};
  LaserFreeAreaCalculator::Params p;
  p.min_valid_beams = 2;
  const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(ranges, 0.0, 0.1, 0.1, 4.0));
  ASSERT_TRUE(a.usable);
  // used ranges 1 2 3 4 1 3: mean 14/6, population variance (sum r^2)/6 - mean^2.
  const double mean = 14.0 / 6.0;
  EXPECT_NEAR(a.range_mean, mean, 1e-12);
  EXPECT_NEAR(a.range_std, std::sqrt(40.0 / 6.0 - mean * mean), 1e-12);
  EXPECT_NEAR(a.max_range_ratio, 1.0 / 6.0, 1e-12);
  // Neighbour differences 1 1 1 3 2: those > 0.5 m are all 5 of 5.
  EXPECT_NEAR(a.discontinuity_ratio, 1.0, 1e-12);
  double expected = 0.0;
  const double used[] = {1, 2, 3, 4, 1, 3};
  for (int i = 0; i + 1 < 6; ++i) expected += 0.5 * used[i] * used[i + 1] * std::sin(0.1);
  EXPECT_NEAR(a.area, expected, 1e-12);
}

TEST(LaserFreeArea, NegativeIncrementIsTheMirrorImage) {
  std::vector<float> ranges(181);
  for (int i = 0; i < 181; ++i) ranges[i] = static_cast<float>(1.0 + 0.01 * i);
  const LaserFreeAreaCalculator calc;
  const LaserFreeArea ccw = calc.compute(view(ranges, -0.5 * kPi, kDeg, 0.1, 30.0));
  const LaserFreeArea cw = calc.compute(view(ranges, 0.5 * kPi, -kDeg, 0.1, 30.0));
  ASSERT_TRUE(cw.usable);
  EXPECT_EQ(cw.geometry, ScanGeometryStatus::kNegativeIncrement);
  EXPECT_EQ(ccw.geometry, ScanGeometryStatus::kOk);
  EXPECT_DOUBLE_EQ(cw.area, ccw.area);
}

TEST(LaserFreeArea, BadInputIsUnusableAndFinite) {
  const LaserFreeAreaCalculator calc;
  std::vector<float> ok(100, 2.f);
  std::vector<float> none;
  struct Case {
    LaserScanView v;
    ScanGeometryStatus expected;
  };
  std::vector<Case> cases = {
      {view(none, 0.0, 0.01, 0.1, 10.0), ScanGeometryStatus::kEmpty},
      {view(ok, 0.0, 0.0, 0.1, 10.0), ScanGeometryStatus::kZeroIncrement},
      {view(ok, std::nan(""), 0.01, 0.1, 10.0), ScanGeometryStatus::kNonFiniteAngle},
      {view(ok, 0.0, std::numeric_limits<double>::infinity(), 0.1, 10.0), ScanGeometryStatus::kNonFiniteAngle},
      {view(ok, 0.0, 0.1, 0.1, 10.0), ScanGeometryStatus::kFieldOfViewTooLarge},  // 99 * 0.1 rad > 2 pi
      {view(ok, 0.0, 0.01, 0.1, std::nan("")), ScanGeometryStatus::kBadRangeLimits},
      {view(ok, 0.0, 0.01, 5.0, 1.0), ScanGeometryStatus::kBadRangeLimits},
      {view(ok, 0.0, 0.01, 0.1, 0.0), ScanGeometryStatus::kBadRangeLimits},
  };
  for (const Case& c : cases) {
    const LaserFreeArea a = calc.compute(c.v);
    EXPECT_FALSE(a.usable) << toString(c.expected);
    EXPECT_EQ(a.geometry, c.expected) << toString(a.geometry);
    EXPECT_EQ(a.area, 0.0);
    EXPECT_TRUE(std::isfinite(a.range_mean) && std::isfinite(a.compactness));
  }
  LaserScanView null_ranges = view(ok, 0.0, 0.01, 0.1, 10.0);
  null_ranges.ranges = nullptr;
  EXPECT_FALSE(calc.compute(null_ranges).usable);

  // Too few valid beams: 9 of 100 finite, the rest NaN treated as invalid.
  std::vector<float> sparse(100, kNaN);
  for (int i = 0; i < 9; ++i) sparse[i] = 1.f;
  LaserFreeAreaCalculator::Params p;
  p.nan_is_no_return = false;
  p.min_valid_fraction = 0.0;
  const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(sparse, 0.0, 0.01, 0.1, 10.0));
  EXPECT_FALSE(a.usable);  // min_valid_beams = 10
  EXPECT_EQ(a.counts.returns, 9u);
  // Half the beams below range_min: min_valid_fraction 0.5 still passes at exactly half...
  std::vector<float> half(100, 2.f);
  for (int i = 0; i < 50; ++i) half[i] = 0.0f;
  EXPECT_TRUE(calc.compute(view(half, 0.0, 0.01, 0.1, 10.0)).usable);
  half[50] = 0.0f;  // ...and fails one beam below it
  EXPECT_FALSE(calc.compute(view(half, 0.0, 0.01, 0.1, 10.0)).usable);
}

TEST(ScanGeometry, Check) {
  EXPECT_EQ(checkScanGeometry(-0.5 * kPi, 0.5 * kPi, kDeg, 181), ScanGeometryStatus::kOk);
  EXPECT_EQ(checkScanGeometry(-0.5 * kPi, 0.5 * kPi, kDeg, 180), ScanGeometryStatus::kOk);  // one short: tolerated
  EXPECT_EQ(checkScanGeometry(-0.5 * kPi, 0.5 * kPi, kDeg, 179), ScanGeometryStatus::kInconsistentSize);
  EXPECT_EQ(checkScanGeometry(-0.5 * kPi, 0.5 * kPi, kDeg, 360), ScanGeometryStatus::kInconsistentSize);
  EXPECT_EQ(checkScanGeometry(0.5 * kPi, -0.5 * kPi, -kDeg, 181), ScanGeometryStatus::kNegativeIncrement);
  EXPECT_EQ(checkScanGeometry(0.0, 1.0, 0.0, 181), ScanGeometryStatus::kZeroIncrement);
  EXPECT_EQ(checkScanGeometry(0.0, std::nan(""), kDeg, 181), ScanGeometryStatus::kNonFiniteAngle);
  EXPECT_EQ(checkScanGeometry(0.0, 1.0, kDeg, 0), ScanGeometryStatus::kEmpty);
  EXPECT_EQ(checkScanGeometry(0.0, 4.0 * kPi, kDeg, 721), ScanGeometryStatus::kFieldOfViewTooLarge);
  EXPECT_EQ(checkScanGeometry(-kPi, kPi - kDeg, kDeg, 360), ScanGeometryStatus::kOk);
  EXPECT_STREQ(toString(ScanGeometryStatus::kInconsistentSize), "inconsistent_size");
}

TEST(LaserFreeArea, MaxFreeAreaBound) {
  EXPECT_NEAR(laserMaxFreeArea(kPi, 80.0), 0.5 * 6400.0 * kPi, 1e-9);
  EXPECT_NEAR(laserMaxFreeArea(3.0 * kPi, 2.0), 0.5 * 4.0 * 2.0 * kPi, 1e-12);  // capped at a full turn
}

// ---- sonar ---------------------------------------------------------------------------------

SonarTransducer cone(double x, double y, double yaw, double aperture, double max_range = 5.0) {
  SonarTransducer t;
  t.x = x;
  t.y = y;
  t.yaw = yaw;
  t.aperture = aperture;
  t.min_range = 0.05;
  t.max_range = max_range;
  return t;
}

// ---- scan geometry (place cap, jumps, shape) -----------------------------------------------

// Range from the sensor at the origin to the walls of the rectangle [x0, x1] x [y0, y1] around
// it, along bearing t.
double rectangleRange(double t, double x0, double x1, double y0, double y1) {
  const double c = std::cos(t), s = std::sin(t);
  const double tx = c > 1e-15 ? x1 / c : c < -1e-15 ? x0 / c : std::numeric_limits<double>::infinity();
  const double ty = s > 1e-15 ? y1 / s : s < -1e-15 ? y0 / s : std::numeric_limits<double>::infinity();
  return std::min(tx, ty);
}

std::vector<float> rectangleScan(int n, double angle_min, double inc, double x0, double x1, double y0, double y1) {
  std::vector<float> r(n);
  for (int i = 0; i < n; ++i) r[i] = static_cast<float>(rectangleRange(angle_min + inc * i, x0, x1, y0, y1));
  return r;
}

TEST(LaserScanGeometry, RectangleRoomFromItsCentre) {
  // 2 sqrt(3) x 2 room: its corners at +-30 and +-150 degrees fall on beams of a 1-degree scan,
  // so the polygon of the end points is the rectangle itself.
  const double L = std::sqrt(3.0), W = 1.0;
  const std::vector<float> r = rectangleScan(360, -kPi, kDeg, -L, L, -W, W);
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(r, -kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable);
  ASSERT_TRUE(a.shape_defined);
  // Float ranges (~1e-7 relative) bound the agreement.
  EXPECT_NEAR(a.area, 4.0 * L * W, 1e-5);
  EXPECT_NEAR(a.perimeter, 4.0 * (L + W), 1e-5);
  // Central moments (2L)^2 / 12 and (2W)^2 / 12: elongation 1 - W / L.
  EXPECT_NEAR(a.elongation, 1.0 - W / L, 1e-5);
  EXPECT_NEAR(a.centroid_distance, 0.0, 1e-5);
  EXPECT_EQ(a.capped_ratio, 0.0);
  EXPECT_EQ(a.place_range, 30.0);
}

TEST(LaserScanGeometry, SquareRoomOffCentre) {
  // The square [-sqrt 3, 1]^2 around the sensor: corners at 45, 150, 225 and 300 degrees, all
  // on beams. A square's moments are isotropic; its centroid is ((1 - sqrt 3) / 2) (1, 1).
  const double s3 = std::sqrt(3.0);
  const std::vector<float> r = rectangleScan(360, 0.0, kDeg, -s3, 1.0, -s3, 1.0);
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(r, 0.0, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable && a.shape_defined);
  EXPECT_NEAR(a.area, (1.0 + s3) * (1.0 + s3), 1e-5);
  EXPECT_NEAR(a.elongation, 0.0, 1e-5);
  EXPECT_NEAR(a.centroid_distance, (s3 - 1.0) / std::sqrt(2.0), 1e-5);
  // The room turned by 10 degrees around the sensor (the scan shifted by 10 beams, another beam
  // first): the same shape.
  std::vector<float> rotated = r;
  std::rotate(rotated.begin(), rotated.begin() + 10, rotated.end());
  const LaserFreeArea b = LaserFreeAreaCalculator().compute(view(rotated, 0.0, kDeg, 0.05, 30.0));
  EXPECT_NEAR(b.area, a.area, 1e-9);
  EXPECT_NEAR(b.elongation, a.elongation, 1e-9);
  EXPECT_NEAR(b.centroid_distance, a.centroid_distance, 1e-9);
}

TEST(LaserScanGeometry, LongCorridor) {
  // A closed corridor 2 L x 2 with L = 1 / tan(5 deg) = 11.43 m: corners at +-5 and +-175
  // degrees, on beams. Elongation 1 - tan(5 deg) = 0.9125.
  const double W = 1.0, L = W / std::tan(5.0 * kDeg);
  const std::vector<float> r = rectangleScan(360, -kPi, kDeg, -L, L, -W, W);
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(r, -kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable && a.shape_defined);
  EXPECT_NEAR(a.area, 4.0 * L * W, 1e-4);
  EXPECT_NEAR(a.elongation, 1.0 - W / L, 1e-5);
  EXPECT_NEAR(a.centroid_distance, 0.0, 1e-5);

  // The same corridor under a place cap of 2 m: only the beams that meet a wall nearer than 2 m
  // (|sin t| > 1/2: 30 < |t| < 150 degrees, 2 x 119 beams) are not capped; the polygon is the strip
  // |y| <= 1 in the 2 m disc, less elongated.
  LaserFreeAreaCalculator::Params p;
  p.place_range = 2.0;
  const LaserFreeArea c = LaserFreeAreaCalculator(p).compute(view(r, -kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(c.usable && c.shape_defined);
  EXPECT_EQ(c.place_range, 2.0);
  EXPECT_EQ(c.max_range, 30.0);
  EXPECT_EQ(c.counts.returns, 360u);  // returns all the same: the sensor's cap decides them
  EXPECT_EQ(c.max_range_ratio, 0.0);
  EXPECT_NEAR(c.capped_ratio, (360.0 - 2.0 * 119.0) / 360.0, 1e-12);
  EXPECT_LT(c.elongation, a.elongation);
  EXPECT_LE(c.range_mean, 2.0);
  // The wall meets the 2 m circle on the beams at +-30 and +-150 degrees: wall wedges are exact,
  // the 2 x 60 arc wedges are chords (deficit 0.5 R^2 (d - sin d) each).
  EXPECT_NEAR(c.area, stripDisc(1.0, 2.0) - 120 * 0.5 * 4.0 * (kDeg - std::sin(kDeg)), 1e-5);
}

TEST(LaserScanGeometry, CircleAndSemicircle) {
  // Circle from its centre: the regular 360-gon: isotropic, centred.
  std::vector<float> ring(360, 5.f);
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(ring, -kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable && a.shape_defined);
  EXPECT_NEAR(a.elongation, 0.0, 1e-9);
  EXPECT_NEAR(a.centroid_distance, 0.0, 1e-9);
  EXPECT_EQ(a.jump_mean, 0.0);
  EXPECT_EQ(a.jump_std, 0.0);

  // 181 beams over 180 degrees at r: 180 isosceles triangles of apex angle d = 1 degree, each
  // with its centroid (2/3) r cos(d/2) along its bisector; the bisectors' mean cosine is
  // 1 / (180 sin(d/2)), so the centroid is at (2/3) r / (180 tan(d/2)) (-> 4 r / (3 pi)).
  const double r = 5.0;
  std::vector<float> half(181, static_cast<float>(r));
  const LaserFreeArea s = LaserFreeAreaCalculator().compute(view(half, -0.5 * kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(s.usable && s.shape_defined);
  EXPECT_NEAR(s.centroid_distance, (2.0 / 3.0) * r / (180.0 * std::tan(0.5 * kDeg)), 1e-9);
  // The half disc's central moments: r^2 / 4 across, r^2 (1/4 - 16 / (9 pi^2)) along the axis;
  // the 180-gon differs by O(d^2) ~ 3e-4 relative.
  const double along = 0.25 - 16.0 / (9.0 * kPi * kPi);
  EXPECT_NEAR(s.elongation, 1.0 - std::sqrt(along / 0.25), 1e-3);

  // Every beam beyond a 2 m place cap (returns at 5 m): the fan at 2 m, the same shape.
  LaserFreeAreaCalculator::Params p;
  p.place_range = 2.0;
  const LaserFreeArea c = LaserFreeAreaCalculator(p).compute(view(half, -0.5 * kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(c.usable && c.shape_defined);
  EXPECT_EQ(c.capped_ratio, 1.0);
  EXPECT_EQ(c.counts.returns, 181u);
  EXPECT_EQ(c.range_mean, 2.0);
  EXPECT_NEAR(c.area, 0.5 * 180 * 4.0 * std::sin(kDeg), 1e-9);
  EXPECT_NEAR(c.centroid_distance, s.centroid_distance * 2.0 / r, 1e-9);
  EXPECT_NEAR(c.elongation, s.elongation, 1e-9);
}

TEST(LaserScanGeometry, FullCircleClosesOverTheAngleTheTurnLeaves) {
  // A disc of radius 5 m from its centre under the three ways drivers lay out a full turn.
  const double r = 5.0;
  const double polygon360 = 0.5 * 360 * r * r * std::sin(kDeg);  // the regular 360-gon
  // n inc = 2 pi: 360 beams, the closing pair one increment apart.
  std::vector<float> ring(360, static_cast<float>(r));
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(ring, -kPi, kDeg, 0.05, 30.0));
  // (n - 1) inc = 2 pi: 361 beams, the last one the first again (Gazebo, rplidar): the same
  // 360-gon; the closing pair spans no angle and adds no area (it added one more wedge).
  std::vector<float> repeated(361, static_cast<float>(r));
  const LaserFreeArea b = LaserFreeAreaCalculator().compute(view(repeated, -kPi, kDeg, 0.05, 30.0));
  // (n + 1) inc = 2 pi: 359 beams, one missing at the end: 358 one-degree wedges and one of two.
  std::vector<float> short_ring(359, static_cast<float>(r));
  const LaserFreeArea c = LaserFreeAreaCalculator().compute(view(short_ring, -kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable && b.usable && c.usable);
  EXPECT_NEAR(a.area, polygon360, 1e-9);
  EXPECT_NEAR(b.area, polygon360, 1e-9);
  EXPECT_NEAR(a.perimeter, 360 * 2.0 * r * std::sin(0.5 * kDeg), 1e-9);
  EXPECT_NEAR(b.perimeter, a.perimeter, 1e-9);
  EXPECT_NEAR(b.centroid_distance, 0.0, 1e-9);
  EXPECT_NEAR(b.elongation, 0.0, 1e-9);
  EXPECT_NEAR(c.area, 0.5 * r * r * (358 * std::sin(kDeg) + std::sin(2.0 * kDeg)), 1e-9);
  EXPECT_NEAR(c.perimeter, 2.0 * r * (358 * std::sin(0.5 * kDeg) + std::sin(kDeg)), 1e-9);
  // Its centroid leaves the centre towards the full wedges, away from the 2-degree one (~1e-5 m).
  EXPECT_GT(c.centroid_distance, 0.0);
  EXPECT_LT(c.centroid_distance, 1e-3);
}

TEST(LaserScanGeometry, PlaceCapCountsBeamsAtItForTheGeometryOnly) {
  // Half the beams at 3 m, half at 20 m (returns), a 1-degree 180-degree scan of 180 beams.
  std::vector<float> r(180, 3.f);
  for (int i = 90; i < 180; ++i) r[i] = 20.f;
  const LaserFreeArea off = LaserFreeAreaCalculator().compute(view(r, -0.5 * kPi, kDeg, 0.05, 30.0));
  LaserFreeAreaCalculator::Params p;
  p.place_range = 10.0;
  const LaserFreeArea on = LaserFreeAreaCalculator(p).compute(view(r, -0.5 * kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(off.usable && on.usable);
  EXPECT_DOUBLE_EQ(off.range_mean, 11.5);
  EXPECT_DOUBLE_EQ(on.range_mean, 6.5);
  EXPECT_DOUBLE_EQ(off.range_std, 8.5);
  EXPECT_DOUBLE_EQ(on.range_std, 3.5);
  EXPECT_EQ(off.capped_ratio, 0.0);
  EXPECT_EQ(on.capped_ratio, 0.5);
  EXPECT_EQ(off.max_range_ratio, 0.0);  // what the sensor returned: unchanged by the place cap
  EXPECT_EQ(on.max_range_ratio, 0.0);
  EXPECT_EQ(on.counts.returns, 180u);
  // One jump among 179 neighbouring pairs: 17 m uncapped, 7 m capped.
  EXPECT_NEAR(off.jump_mean, 17.0 / 179.0, 1e-12);
  EXPECT_NEAR(on.jump_mean, 7.0 / 179.0, 1e-12);
  EXPECT_NEAR(on.jump_std, std::sqrt(49.0 / 179.0 - (7.0 / 179.0) * (7.0 / 179.0)), 1e-12);
  // Fan areas: 89 wedges at 3 m, 89 at the (capped) far range, one wedge between.
  const double s = std::sin(kDeg);
  EXPECT_NEAR(off.area, 0.5 * s * (89 * 9.0 + 89 * 400.0 + 60.0), 1e-9);
  EXPECT_NEAR(on.area, 0.5 * s * (89 * 9.0 + 89 * 100.0 + 30.0), 1e-9);
  // No returns count at the place cap too; a cap above max_range is the same as none.
  std::vector<float> inf = r;
  for (int i = 90; i < 180; ++i) inf[i] = kInf;
  const LaserFreeArea none = LaserFreeAreaCalculator(p).compute(view(inf, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_DOUBLE_EQ(none.range_mean, 6.5);
  EXPECT_EQ(none.max_range_ratio, 0.5);
  EXPECT_EQ(none.capped_ratio, 0.5);
  p.place_range = 50.0;
  const LaserFreeArea above = LaserFreeAreaCalculator(p).compute(view(r, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_EQ(above.place_range, 30.0);
  EXPECT_EQ(above.area, off.area);
  EXPECT_EQ(above.jump_mean, off.jump_mean);
}

TEST(LaserScanGeometry, JumpsBetweenNeighbours) {
  std::vector<float> zigzag(181);
  for (int i = 0; i < 181; ++i) zigzag[i] = i % 2 ? 2.f : 1.f;
  const LaserFreeArea a = LaserFreeAreaCalculator().compute(view(zigzag, -0.5 * kPi, kDeg, 0.05, 30.0));
  ASSERT_TRUE(a.usable);
  EXPECT_DOUBLE_EQ(a.jump_mean, 1.0);
  EXPECT_NEAR(a.jump_std, 0.0, 1e-12);
  EXPECT_EQ(a.discontinuity_ratio, 1.0);  // every jump beyond the 0.5 m threshold
  // Dropped beams are bridged: the jump is between the used neighbours.
  std::vector<float> gaps = {1.f, -kInf, 3.f, 3.f, 0.01f, 3.f, 1.f, 1.f, 1.f, 1.f, 1.f, 1.f};
  LaserFreeAreaCalculator::Params p;
  p.min_valid_beams = 2;
  p.min_valid_fraction = 0.0;
  const LaserFreeArea b = LaserFreeAreaCalculator(p).compute(view(gaps, 0.0, kDeg, 0.05, 30.0));
  ASSERT_TRUE(b.usable);
  // Used: 1 3 3 3 1 1 1 1 1 1 (10 beams, 9 pairs): jumps 2, 0, 0, 2, 0 x 5.
  EXPECT_NEAR(b.jump_mean, 4.0 / 9.0, 1e-12);
  EXPECT_NEAR(b.jump_std, std::sqrt(8.0 / 9.0 - 16.0 / 81.0), 1e-12);
}

// Every scalar finite and in its bounds (FreeAreaReading).
void expectFiniteInBounds(const LaserFreeArea& a, const std::string& what) {
  const double R = a.place_range;
  for (double v : {a.area, a.perimeter, a.compactness, a.range_mean, a.range_std, a.max_range_ratio,
                   a.discontinuity_ratio, a.jump_mean, a.jump_std, a.capped_ratio, a.elongation, a.centroid_distance})
    EXPECT_TRUE(std::isfinite(v)) << what;
  EXPECT_GE(a.elongation, 0.0) << what;
  EXPECT_LE(a.elongation, 1.0) << what;
  EXPECT_GE(a.centroid_distance, 0.0) << what;
  EXPECT_LE(a.centroid_distance, R) << what;
  EXPECT_GE(a.jump_mean, 0.0) << what;
  EXPECT_LE(a.jump_mean, R) << what;
  EXPECT_LE(a.jump_std, 0.5 * R) << what;
  EXPECT_GE(a.capped_ratio, 0.0) << what;
  EXPECT_LE(a.capped_ratio, 1.0) << what;
  if (!a.shape_defined) {
    EXPECT_TRUE(a.elongation == 0.0 && a.centroid_distance == 0.0) << what;
  }
  if (!a.usable) {
    EXPECT_TRUE(a.area == 0.0 && a.jump_mean == 0.0 && a.capped_ratio == 0.0 && !a.shape_defined) << what;
  }
}

TEST(LaserScanGeometry, DegenerateScansGiveFiniteOrUndefinedValuesAndCounts) {
  LaserFreeAreaCalculator::Params p;
  p.place_range = 10.0;
  const LaserFreeAreaCalculator calc(p);

  // All beams without a return: no place to describe (min_returns), counted.
  std::vector<float> blind(181, kInf);
  const LaserFreeArea a = calc.compute(view(blind, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_FALSE(a.usable);
  EXPECT_EQ(a.counts.no_return, 181u);
  expectFiniteInBounds(a, "all no return");
  // All beams returned beyond the place cap: usable, every beam capped.
  std::vector<float> far(181, 25.f);
  const LaserFreeArea b = calc.compute(view(far, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_TRUE(b.usable && b.shape_defined);
  EXPECT_EQ(b.capped_ratio, 1.0);
  expectFiniteInBounds(b, "all capped");

  // 3 valid beams (the rest below range_min): unusable by default (min_valid_beams 10) ...
  std::vector<float> three(181, 0.0f);
  three[0] = three[45] = three[90] = 2.f;
  const LaserFreeArea c = calc.compute(view(three, 0.0, kDeg, 0.05, 30.0));
  EXPECT_FALSE(c.usable);
  EXPECT_EQ(c.counts.returns, 3u);
  EXPECT_EQ(c.counts.below_min, 178u);
  expectFiniteInBounds(c, "3 beams, defaults");
  // ... and with min_valid_beams 3: two triangles 0-45-90 degrees at 2 m, mirror images about
  // 45 degrees: area 2 sqrt 2, centroid (sqrt 2 + 2) / 3 from the sensor.
  LaserFreeAreaCalculator::Params few = p;
  few.min_valid_beams = 3;
  few.min_valid_fraction = 0.0;
  const LaserFreeArea d = LaserFreeAreaCalculator(few).compute(view(three, 0.0, kDeg, 0.05, 30.0));
  ASSERT_TRUE(d.usable && d.shape_defined);
  EXPECT_NEAR(d.area, 2.0 * std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(d.centroid_distance, (std::sqrt(2.0) + 2.0) / 3.0, 1e-6);
  expectFiniteInBounds(d, "3 beams");

  // Zero-area polygons: every end point at the sensor (range_min 0, every range 0) ...
  std::vector<float> zero(181, 0.0f);
  const LaserFreeArea e = LaserFreeAreaCalculator(few).compute(view(zero, -0.5 * kPi, kDeg, 0.0, 30.0));
  EXPECT_TRUE(e.usable);
  EXPECT_FALSE(e.shape_defined);
  EXPECT_EQ(e.area, 0.0);
  EXPECT_EQ(e.compactness, 0.0);
  expectFiniteInBounds(e, "all at the sensor");
  // ... one beam out, the rest at the sensor: a segment ...
  std::vector<float> one = zero;
  one[90] = 4.f;
  const LaserFreeArea f = LaserFreeAreaCalculator(few).compute(view(one, -0.5 * kPi, kDeg, 0.0, 30.0));
  EXPECT_TRUE(f.usable);
  EXPECT_FALSE(f.shape_defined);
  expectFiniteInBounds(f, "one beam out");
  // ... or the two end beams of a 180-degree scan, collinear through the sensor.
  std::vector<float> ends(181, 0.0f);
  ends[0] = 3.f;
  ends[180] = 5.f;
  LaserFreeAreaCalculator::Params two = few;
  two.min_valid_beams = 2;
  const LaserFreeArea g = LaserFreeAreaCalculator(two).compute(view(ends, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_TRUE(g.usable);
  EXPECT_FALSE(g.shape_defined);
  EXPECT_EQ(g.area, 0.0);
  expectFiniteInBounds(g, "collinear");

  // NaN ranges: no returns at the (place) cap by default; dropped when nan_is_no_return is false.
  std::vector<float> nan_half(180, 3.f);
  for (int i = 0; i < 180; i += 2) nan_half[i] = kNaN;
  const LaserFreeArea h = calc.compute(view(nan_half, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_TRUE(h.usable);
  EXPECT_EQ(h.counts.nan, 90u);
  EXPECT_DOUBLE_EQ(h.range_mean, 6.5);
  EXPECT_EQ(h.capped_ratio, 0.5);
  expectFiniteInBounds(h, "NaN = no return");
  LaserFreeAreaCalculator::Params drop = p;
  drop.nan_is_no_return = false;
  const LaserFreeArea i = LaserFreeAreaCalculator(drop).compute(view(nan_half, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_TRUE(i.usable);
  EXPECT_EQ(i.counts.dropped, 90u);
  EXPECT_DOUBLE_EQ(i.range_mean, 3.0);
  EXPECT_EQ(i.jump_mean, 0.0);
  expectFiniteInBounds(i, "NaN dropped");
  std::vector<float> all_nan(180, kNaN);
  const LaserFreeArea j = calc.compute(view(all_nan, -0.5 * kPi, kDeg, 0.05, 30.0));
  EXPECT_FALSE(j.usable);
  expectFiniteInBounds(j, "all NaN");
}

TEST(LaserScanGeometry, GarbageScansStayFiniteAndInBounds) {
  // Seeded random scans mixing NaN, +-Inf, negative, zero, huge (float max) and ordinary ranges.
  std::mt19937 rng(20261220);
  const float specials[] = {kNaN, kInf, -kInf, -1.f, 0.f, std::numeric_limits<float>::max(), 1e-30f, 1e30f};
  std::uniform_int_distribution<int> pick(0, 15);
  std::uniform_real_distribution<float> range(0.f, 40.f);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 3 + trial % 400;
    std::vector<float> r(n);
    for (float& v : r) {
      const int k = pick(rng);
      v = k < 8 ? specials[k] : range(rng);
    }
    LaserFreeAreaCalculator::Params p;
    p.min_valid_beams = 2;
    p.min_valid_fraction = 0.0;
    p.place_range = trial % 3 == 0 ? 0.0 : 10.0;
    p.nan_is_no_return = trial % 2 == 0;
    const double fov = trial % 5 == 0 ? 2.0 * kPi : kPi;
    const double rmax = trial % 7 == 0 ? 3.0e38 : 30.0;
    const LaserFreeArea a = LaserFreeAreaCalculator(p).compute(view(r, -1.0, fov / n, 0.0, rmax));
    expectFiniteInBounds(a, "trial " + std::to_string(trial));
  }
}

TEST(LaserScanGeometry, PlaceRangeValidates) {
  LaserFreeAreaCalculator::Params p;
  EXPECT_EQ(p.validate(), "");
  p.place_range = 10.0;
  EXPECT_EQ(p.validate(), "");
  for (double bad : {-1.0, std::nan(""), std::numeric_limits<double>::infinity(), 1e39}) {
    p.place_range = bad;
    EXPECT_NE(p.validate().find("place_range"), std::string::npos) << bad;
  }
}

TEST(SectorUnion, OneSector) {
  const SectorUnion u = sectorUnion({cone(0.3, -0.2, 0.7, 0.5)}, {2.0});
  EXPECT_NEAR(u.area, 0.5 * 0.5 * 4.0, 1e-12);
  EXPECT_NEAR(u.perimeter, 2.0 * 2.0 + 2.0 * 0.5, 1e-12);
}

TEST(SectorUnion, SameApexOverlapIsTheUnionOfAngles) {
  // Headings 0 and 20 degrees, 30-degree cones: [-15, 5] at R1 alone, [5, 35] covered by R2 > R1.
  const double a = 30.0 * kDeg;
  const SectorUnion u = sectorUnion({cone(0.0, 0.0, 0.0, a), cone(0.0, 0.0, 20.0 * kDeg, a)}, {2.0, 3.0});
  EXPECT_NEAR(u.area, 0.5 * (20.0 * kDeg) * 4.0 + 0.5 * (30.0 * kDeg) * 9.0, 1e-12);
  // Equal radii: one sector of 50 degrees.
  const SectorUnion v = sectorUnion({cone(0.0, 0.0, 0.0, a), cone(0.0, 0.0, 20.0 * kDeg, a)}, {3.0, 3.0});
  EXPECT_NEAR(v.area, 0.5 * (50.0 * kDeg) * 9.0, 1e-12);
  EXPECT_NEAR(v.perimeter, 2.0 * 3.0 + 3.0 * 50.0 * kDeg, 1e-9);
}

TEST(SectorUnion, IdenticalAndNestedSectors) {
  const SonarTransducer c = cone(0.1, 0.2, 1.0, 0.4);
  EXPECT_NEAR(sectorUnion({c, c, c}, {2.0, 2.0, 2.0}).area, 0.5 * 0.4 * 4.0, 1e-12);
  EXPECT_NEAR(sectorUnion({c, c}, {2.0, 1.0}).area, 0.5 * 0.4 * 4.0, 1e-12);
  // A narrow cone well inside a wide one.
  EXPECT_NEAR(sectorUnion({cone(0, 0, 0, 1.0), cone(0.5, 0.0, 0.0, 0.2)}, {3.0, 1.0}).area, 0.5 * 1.0 * 9.0, 1e-12);
}

TEST(SectorUnion, TilingAtOneApexIsADisc) {
  std::vector<SonarTransducer> ring;
  for (int k = 0; k < 12; ++k) ring.push_back(cone(0.0, 0.0, k * 30.0 * kDeg, 30.0 * kDeg));
  const SectorUnion u = sectorUnion(ring, std::vector<double>(12, 2.5));
  EXPECT_NEAR(u.area, kPi * 2.5 * 2.5, 1e-9);
  EXPECT_NEAR(u.perimeter, 2.0 * kPi * 2.5, 1e-9);  // shared edges are interior
}

TEST(SonarFreeArea, ConesAgainstTheWallsOfASquareRoom) {
  // Four transducers at (+-a, 0), (0, +-a) facing outward in a square room of half side L:
  // each axis meets its wall at right angles, so the first echo within the cone is at L - a
  // and the cones (30 degrees, 90 apart) do not overlap: the free area is 4 * 0.5 * ap * (L - a)^2.
  const double a = 0.2, L = 3.0, ap = 30.0 * kDeg;
  SonarFreeAreaCalculator::Params p;
  p.transducers = {cone(a, 0, 0, ap), cone(0, a, 0.5 * kPi, ap), cone(-a, 0, kPi, ap), cone(0, -a, -0.5 * kPi, ap)};
  const SonarFreeAreaCalculator calc(p);
  const SonarFreeArea s = calc.compute(std::vector<double>(4, L - a));
  ASSERT_TRUE(s.usable);
  EXPECT_NEAR(s.area, 4.0 * 0.5 * ap * (L - a) * (L - a), 1e-12);
  EXPECT_EQ(s.counts.returns, 4u);
  EXPECT_NEAR(s.range_mean, L - a, 1e-12);
  EXPECT_NEAR(calc.maxArea(), 4.0 * 0.5 * ap * 25.0, 1e-12);
  EXPECT_EQ(calc.maxRange(), 5.0);
}

// Fraction of uniformly drawn points of a box inside any sector: an unbiased estimate of the
// union area with binomial standard error.
void monteCarlo(const std::vector<SonarTransducer>& cones, const std::vector<double>& radii, std::uint64_t seed,
                double* estimate, double* sigma) {
  double x0 = 1e9, x1 = -1e9, y0 = 1e9, y1 = -1e9;
  for (std::size_t k = 0; k < cones.size(); ++k) {
    x0 = std::min(x0, cones[k].x - radii[k]);
    x1 = std::max(x1, cones[k].x + radii[k]);
    y0 = std::min(y0, cones[k].y - radii[k]);
    y1 = std::max(y1, cones[k].y + radii[k]);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(x0, x1), uy(y0, y1);
  const int n = 400000;
  int hits = 0;
  for (int s = 0; s < n; ++s) {
    const double x = ux(rng), y = uy(rng);
    for (std::size_t k = 0; k < cones.size(); ++k) {
      const double dx = x - cones[k].x, dy = y - cones[k].y;
      if (dx * dx + dy * dy > radii[k] * radii[k]) continue;
      if (std::abs(std::remainder(std::atan2(dy, dx) - cones[k].yaw, 2.0 * kPi)) <= 0.5 * cones[k].aperture) {
        ++hits;
        break;
      }
    }
  }
  const double box = (x1 - x0) * (y1 - y0), p = static_cast<double>(hits) / n;
  *estimate = box * p;
  *sigma = box * std::sqrt(p * (1.0 - p) / n);
}

TEST(SectorUnion, OverlappingRingMatchesMonteCarlo) {
  // 16 transducers on a 0.25 m ring, cones wider than their spacing so neighbours overlap,
  // random echoes; plus a cluttered set of arbitrary sectors. Tolerance: 4 standard errors.
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> range(0.3, 5.0), pos(-1.0, 1.0), ang(-kPi, kPi), aperture(0.2, 1.2);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<SonarTransducer> cones;
    std::vector<double> radii;
    for (int k = 0; k < 16; ++k) {
      const double b = k * 2.0 * kPi / 16;
      if (trial < 2) {
        cones.push_back(cone(0.25 * std::cos(b), 0.25 * std::sin(b), b, (trial == 0 ? 30.0 : 60.0) * kDeg));
      } else {
        cones.push_back(cone(pos(rng), pos(rng), ang(rng), aperture(rng)));
      }
      radii.push_back(range(rng));
    }
    double mc, sigma;
    monteCarlo(cones, radii, 1000 + trial, &mc, &sigma);
    const SectorUnion u = sectorUnion(cones, radii);
    EXPECT_NEAR(u.area, mc, 4.0 * sigma) << "trial " << trial;
    double sum = 0.0;
    for (std::size_t k = 0; k < cones.size(); ++k) sum += 0.5 * cones[k].aperture * radii[k] * radii[k];
    EXPECT_LT(u.area, sum) << "cones overlap, so the union is below the sum";
  }
}

TEST(SonarFreeArea, ReadingSemantics) {
  SonarFreeAreaCalculator::Params p;
  const double ap = 20.0 * kDeg;
  for (int k = 0; k < 8; ++k) p.transducers.push_back(cone(0, 0, k * 45.0 * kDeg, ap, 4.0));
  const SonarFreeAreaCalculator calc(p);
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  // echo, NaN (no echo), +Inf (no echo), >= max (no echo), -Inf (dropped), below min (dropped), echo, echo
  const std::vector<double> r = {1.0, nan, inf, 4.5, -inf, 0.01, 2.0, 3.0};
  const SonarFreeArea s = calc.compute(r);
  ASSERT_TRUE(s.usable);
  EXPECT_NEAR(s.area, 0.5 * ap * (1.0 + 3 * 16.0 + 4.0 + 9.0), 1e-12);
  EXPECT_EQ(s.counts.returns, 3u);
  EXPECT_EQ(s.counts.no_return, 3u);
  EXPECT_EQ(s.counts.nan, 1u);
  EXPECT_EQ(s.counts.pos_inf, 1u);
  EXPECT_EQ(s.counts.above_max, 1u);
  EXPECT_EQ(s.counts.neg_inf, 1u);
  EXPECT_EQ(s.counts.below_min, 1u);
  EXPECT_EQ(s.counts.dropped, 2u);
  EXPECT_NEAR(s.max_range_ratio, 0.5, 1e-12);
  EXPECT_NEAR(s.range_mean, (1.0 + 4.0 * 3 + 2.0 + 3.0) / 6.0, 1e-12);

  p.nan_is_no_echo = false;
  EXPECT_NEAR(SonarFreeAreaCalculator(p).compute(r).area, 0.5 * ap * (1.0 + 2 * 16.0 + 4.0 + 9.0), 1e-12);

  // Too few valid: 3 of 8 used < 50 %.
  const SonarFreeArea few = calc.compute({1.0, 1.0, 1.0, -inf, -inf, -inf, -inf, -inf});
  EXPECT_FALSE(few.usable);
  EXPECT_EQ(few.area, 0.0);
  // Wrong size: no reading.
  const SonarFreeArea wrong = calc.compute({1.0, 2.0});
  EXPECT_FALSE(wrong.usable);
  EXPECT_EQ(wrong.counts.total, 2u);
}

TEST(SonarFreeArea, ParamsValidate) {
  SonarFreeAreaCalculator::Params p;
  EXPECT_NE(p.validate(), "");  // no transducers
  p.transducers = {cone(0, 0, 0, 0.5)};
  EXPECT_EQ(p.validate(), "");
  p.transducers[0].aperture = 4.0;
  EXPECT_NE(p.validate(), "");
  p.transducers[0].aperture = 0.5;
  p.transducers[0].max_range = 0.01;
  EXPECT_NE(p.validate(), "");
}

TEST(SonarAssignment, ByIndexAndByBearing) {
  SonarFreeAreaCalculator::Params p;
  for (int k = 0; k < 4; ++k) {
    const double b = k * 0.5 * kPi;
    p.transducers.push_back(cone(0.2 * std::cos(b), 0.2 * std::sin(b), b, 30.0 * kDeg));
  }
  const SonarFreeAreaCalculator calc(p);
  // One point per transducer, in order: distances from each transducer.
  const std::vector<Point2> in_order = {{1.2, 0.0}, {0.0, 2.2}, {-0.7, 0.0}, {0.0, -3.2}};
  const SonarAssignment a = calc.assignEchoes(in_order);
  ASSERT_TRUE(a.by_index);
  EXPECT_NEAR(a.ranges[0], 1.0, 1e-12);
  EXPECT_NEAR(a.ranges[1], 2.0, 1e-12);
  EXPECT_NEAR(a.ranges[2], 0.5, 1e-12);
  EXPECT_NEAR(a.ranges[3], 3.0, 1e-12);
  EXPECT_EQ(a.outside_cones, 0u);
  // The same points in the wrong order are flagged (the geometry does not match).
  const SonarAssignment swapped = calc.assignEchoes({in_order[1], in_order[0], in_order[2], in_order[3]});
  EXPECT_EQ(swapped.outside_cones, 2u);

  // Fewer points than transducers: nearest bearing; the closer of two points wins; a point in
  // no cone is ignored; silent transducers get +Inf.
  const SonarAssignment b = calc.assignEchoes({{1.2, 0.05}, {2.2, 0.0}, {1.0, 1.0}});
  EXPECT_FALSE(b.by_index);
  EXPECT_NEAR(b.ranges[0], std::hypot(1.0, 0.05), 1e-12);
  EXPECT_EQ(b.shadowed, 1u);
  EXPECT_EQ(b.outside_cones, 1u);  // (1, 1) is 45 degrees off every axis
  EXPECT_TRUE(std::isinf(b.ranges[1]) && b.ranges[1] > 0);
  EXPECT_EQ(b.assigned, 1u);

  // Empty cloud: no reading.
  const SonarAssignment e = calc.assignEchoes({});
  EXPECT_TRUE(e.empty);
  EXPECT_FALSE(calc.compute(e.ranges).usable);
  // Non-finite points are counted and ignored.
  const SonarAssignment nf = calc.assignEchoes({{std::nan(""), 0.0}, {1.0, 0.0}});
  EXPECT_EQ(nf.non_finite, 1u);
  EXPECT_EQ(nf.assigned, 1u);
}

// RosAria's sonar cloud: one point per transducer in the robot-centre frame, float32, a silent
// transducer as the point 5 m along its axis. The P3-DX front ring (ARIA params/p3dx.p: x, y mm,
// heading deg); transducers 0 and 3 heard echoes at 2 m and 4.999 m (1 mm short of the maximum).
TEST(SonarAssignment, RosAriaMaxRangePointsAreNoEcho) {
  const double ring[8][3] = {{69, 136, 90},  {114, 119, 50},  {148, 78, 30},   {166, 27, 10},
                             {166, -27, -10}, {148, -78, -30}, {114, -119, -50}, {69, -136, -90}};
  const double range[8] = {2.0, 5.0, 5.0, 4.999, 5.0, 5.0, 5.0, 5.0};
  SonarFreeAreaCalculator::Params p;
  std::vector<Point2> cloud;
  int raw_below_max = 0;  // float32 rounding puts some silent points just inside 5 m
  for (int k = 0; k < 8; ++k) {
    const double x = ring[k][0] / 1000.0, y = ring[k][1] / 1000.0, h = ring[k][2] * kDeg;
    p.transducers.push_back(cone(x, y, h, 30.0 * kDeg, 5.0));
    const float px = static_cast<float>(x + range[k] * std::cos(h)), py = static_cast<float>(y + range[k] * std::sin(h));
    cloud.push_back({px, py});
    if (range[k] == 5.0 && std::hypot(px - x, py - y) < 5.0) ++raw_below_max;
  }
  if (raw_below_max == 0) {
    // This build's float rounding left every silent point at or past 5 m: move one 20 um inside
    // (within the 0.1 mm tolerance) so the test always exercises it.
    const double x = ring[1][0] / 1000.0, y = ring[1][1] / 1000.0, h = ring[1][2] * kDeg;
    cloud[1] = {static_cast<float>(x + (5.0 - 2e-5) * std::cos(h)), static_cast<float>(y + (5.0 - 2e-5) * std::sin(h))};
    ++raw_below_max;
  }
  ASSERT_GT(raw_below_max, 0) << "the float32 points should exercise the tolerance";
  const SonarFreeAreaCalculator calc(p);
  const SonarAssignment a = calc.assignEchoes(cloud);
  ASSERT_TRUE(a.by_index);
  EXPECT_EQ(a.outside_cones, 0u);
  EXPECT_NEAR(a.ranges[0], 2.0, 1e-5);
  EXPECT_NEAR(a.ranges[3], 4.999, 1e-5);  // a real echo 1 mm short stays an echo
  for (int k : {1, 2, 4, 5, 6, 7}) EXPECT_NEAR(a.ranges[k], 5.0, 1e-5) << k;  // no echo: counted below
  const SonarFreeArea s = calc.compute(a.ranges);
  ASSERT_TRUE(s.usable);
  EXPECT_EQ(s.counts.returns, 2u);
  EXPECT_EQ(s.counts.no_return, 6u);
  EXPECT_DOUBLE_EQ(s.max_range_ratio, 0.75);
}

TEST(RangeSweepAssembler, ClosesASweepWhenCompleteOrWhenATransducerRepeats) {
  RangeSweepAssembler a(3);
  std::vector<RangeSweep> done;
  a.add(0, 1.0, 1.5, 5.0, &done);
  a.add(1, 1.1, 5.0, 5.0, &done);  // at max_range: no echo
  EXPECT_TRUE(done.empty());
  a.add(2, 1.2, 2.5, 5.0, &done);  // every transducer reported: complete
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(done[0].ranges, (std::vector<double>{1.5, std::numeric_limits<double>::infinity(), 2.5}));
  EXPECT_DOUBLE_EQ(done[0].stamp, 1.2);
  a.add(0, 2.0, 1.0, 5.0, &done);
  a.add(0, 2.1, 1.1, 5.0, &done);  // transducer 0 again: the sweep closes with 1 and 2 silent
  ASSERT_EQ(done.size(), 2u);
  EXPECT_DOUBLE_EQ(done[1].ranges[0], 1.0);
  EXPECT_EQ(done[1].ranges[1], -std::numeric_limits<double>::infinity());
  EXPECT_DOUBLE_EQ(done[1].stamp, 2.0);
  a.add(7, 2.2, 1.0, 5.0, &done);  // no such transducer: ignored
  EXPECT_EQ(done.size(), 2u);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

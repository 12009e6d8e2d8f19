#include "topo_em/core/free_area.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace topo_em {
namespace core {

namespace {

// One range reading, laser beam or sonar echo, classified as the class comments of free_area.h
// say (REP 117 where it speaks) and counted in *k. Returns false when the reading is dropped;
// otherwise *used is the range it counts at: the reading itself, or `cap` for a no-return.
bool classifyReading(double r, double range_min, double range_max, double cap, bool nan_is_no_return,
                     RangeCounts* k, double* used) {
  if (std::isnan(r)) {
    ++k->nan;
    if (!nan_is_no_return) {
      ++k->dropped;
      return false;
    }
  } else if (std::isinf(r)) {
    if (r < 0.0) {
      ++k->neg_inf;
      ++k->dropped;
      return false;
    }
    ++k->pos_inf;
  } else if (r < range_min || r < 0.0) {
    ++k->below_min;
    ++k->dropped;
    return false;
  } else if (r > range_max) {
    ++k->above_max;
  } else if (r < cap) {
    ++k->returns;
    *used = r;
    return true;
  }
  ++k->no_return;
  *used = cap;
  return true;
}

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
// Below this |increment| bearings are meaningless (a 1e-9 rad step is 6e9 beams per turn).
constexpr double kMinIncrement = 1e-9;
// Longest range a LaserScan or Range message can hold (float32) [m]. Beyond it, r^2 in the area
// sums is no longer safely finite (a log's 1e300 "maximum range" made an infinite free area).
constexpr double kMaxRange = std::numeric_limits<float>::max();
// Longest sonar range accepted [m] (ultrasonic sensors reach ~10 m). sectorUnion's tolerances are
// 1e-10 of the largest cone of a group: a 3.4e38 m cone (valid as a float) made them 3e28 m and
// erased every other cone's boundary. Under this bound they stay below 1e-7 m.
constexpr double kMaxSonarRange = 1000.0;

// Running mean / population variance of the used ranges (Welford: no cancellation).
struct RangeMoments {
  std::size_t n = 0;
  double mean = 0.0;
  double m2 = 0.0;
  void add(double r) {
    ++n;
    const double d = r - mean;
    mean += d / static_cast<double>(n);
    m2 += d * (r - mean);
  }
  double stddev() const { return n > 0 ? std::sqrt(std::max(0.0, m2 / static_cast<double>(n))) : 0.0; }
};

std::size_t requiredCount(int min_count, double min_fraction, std::size_t total) {
  const double by_fraction = std::ceil(min_fraction * static_cast<double>(total) - 1e-9);
  return std::max(static_cast<std::size_t>(std::max(min_count, 0)),
                  static_cast<std::size_t>(std::max(by_fraction, 0.0)));
}

double clampCompactness(double area, double perimeter) {
  if (!(perimeter > 0.0)) return 0.0;
  return std::min(1.0, std::max(0.0, 4.0 * kPi * area / (perimeter * perimeter)));
}

// Unusable readings report zero scalars (never stale or non-finite values) but keep counts.
void clearScalars(FreeAreaReading* r) {
  r->usable = false;
  r->area = r->perimeter = r->compactness = 0.0;
  r->range_mean = r->range_std = r->max_range_ratio = r->discontinuity_ratio = 0.0;
  r->jump_mean = r->jump_std = r->capped_ratio = 0.0;
  r->shape_defined = false;
  r->elongation = r->centroid_distance = 0.0;
}

// Area moments of a fan of triangles (origin, p, q), the free polygon of a laser scan
// (free_area.h, LaserFreeAreaCalculator): exact sums, see the class comment.
struct FanMoments {
  double c = 0.0;                      // sum of the cross products: twice the area
  double sx = 0.0, sy = 0.0;           // 6 int x dA, 6 int y dA
  double sxx = 0.0, syy = 0.0;         // 12 int x^2 dA, 12 int y^2 dA
  double sxy = 0.0;                    // 24 int x y dA
  void add(double px, double py, double qx, double qy) {
    const double w = px * qy - qx * py;
    c += w;
    sx += w * (px + qx);
    sy += w * (py + qy);
    sxx += w * (px * px + px * qx + qx * qx);
    syy += w * (py * py + py * qy + qy * qy);
    sxy += w * (2.0 * px * py + px * qy + qx * py + 2.0 * qx * qy);
  }
  // Elongation and centroid distance into *r (shape_defined false when the fan has no area).
  void shape(double place_range, FreeAreaReading* r) const {
    r->shape_defined = false;
    r->elongation = r->centroid_distance = 0.0;
    // Below this area [m^2, relative to the cap^2] the moments are rounding noise.
    if (!(c > 2e-9 * place_range * place_range) || !std::isfinite(sxx + syy + sxy)) return;
    const double cx = sx / (3.0 * c), cy = sy / (3.0 * c);
    const double vxx = sxx / (6.0 * c) - cx * cx;
    const double vyy = syy / (6.0 * c) - cy * cy;
    const double vxy = sxy / (12.0 * c) - cx * cy;
    // Eigenvalues of [[vxx, vxy], [vxy, vyy]] (closed form: a 2x2 needs no Eigen solver).
    const double mid = 0.5 * (vxx + vyy);
    const double half = std::hypot(0.5 * (vxx - vyy), vxy);
    const double lmax = mid + half;
    const double lmin = std::max(0.0, mid - half);
    if (!(lmax > 0.0) || !std::isfinite(lmax)) return;
    r->shape_defined = true;
    r->elongation = std::min(1.0, std::max(0.0, 1.0 - std::sqrt(std::min(1.0, lmin / lmax))));
    r->centroid_distance = std::min(place_range, std::hypot(cx, cy));
  }
};

// ---- sector union (Green's theorem) -------------------------------------------------------

struct Vec {
  double x, y;
};
inline Vec operator+(Vec a, Vec b) { return {a.x + b.x, a.y + b.y}; }
inline Vec operator-(Vec a, Vec b) { return {a.x - b.x, a.y - b.y}; }
inline Vec operator*(double s, Vec a) { return {s * a.x, s * a.y}; }
inline double dot(Vec a, Vec b) { return a.x * b.x + a.y * b.y; }
inline double cross(Vec a, Vec b) { return a.x * b.y - a.y * b.x; }
inline Vec unit(double angle) { return {std::cos(angle), std::sin(angle)}; }

struct Sector {
  Vec c;          // apex
  double r;       // radius
  double a1, a2;  // arc from a1 to a2 = a1 + aperture, counter-clockwise
  Vec u1, u2;     // unit(a1), unit(a2)
  Vec p1, p2;     // c + r u1, c + r u2
  Vec lo, hi;     // bounding box
};

// The box of apex, arc ends and whichever of the four axis extremes the arc passes.
void boundSector(Sector* s) {
  s->lo = s->hi = s->c;
  auto grow = [s](Vec p) {
    s->lo = {std::min(s->lo.x, p.x), std::min(s->lo.y, p.y)};
    s->hi = {std::max(s->hi.x, p.x), std::max(s->hi.y, p.y)};
  };
  grow(s->p1);
  grow(s->p2);
  for (int k = -4; k <= 8; ++k) {
    const double axis = k * 0.5 * kPi;
    if (axis > s->a1 && axis < s->a2) grow(s->c + s->r * unit(axis));
  }
}

// On the circle of o, is p on o's arc (inside its wedge, with slack tol)? Only there does
// crossing the circle change whether a point is in o.
bool inWedge(const Sector& o, Vec p, double tol) {
  const Vec d = p - o.c;
  return cross(o.u1, d) >= -tol && cross(d, o.u2) >= -tol;
}

// Strict interior (points on the boundary are outside).
bool strictlyInside(const Sector& s, Vec p) {
  const Vec d = p - s.c;
  return dot(d, d) < s.r * s.r && cross(s.u1, d) > 0.0 && cross(d, s.u2) > 0.0;
}

// Angle of v normalised into [a1, a1 + 2 pi).
double angleFrom(double a1, Vec v) {
  double a = std::atan2(v.y, v.x);
  while (a < a1) a += kTwoPi;
  while (a >= a1 + kTwoPi) a -= kTwoPi;
  return a;
}

// Parameters t of p + t d (any t) on the circle (c, r).
int lineCircle(Vec p, Vec d, Vec c, double r, double t[2]) {
  const Vec f = p - c;
  const double a = dot(d, d);
  if (!(a > 0.0)) return 0;
  const double b = 2.0 * dot(f, d);
  const double cc = dot(f, f) - r * r;
  const double disc = b * b - 4.0 * a * cc;
  if (disc < 0.0) return 0;
  const double sq = std::sqrt(disc);
  t[0] = (-b - sq) / (2.0 * a);
  t[1] = (-b + sq) / (2.0 * a);
  return 2;
}

// Split points of the boundary piece "segment p -> q" of one sector against sector o:
// every point where the piece may enter or leave o. Extra points are harmless (a piece is
// only split more finely); missing ones are not, hence the vertex projections that catch
// collinear overlaps.
void segmentSplits(Vec p, Vec q, const Sector& o, double tol, std::vector<double>* ts) {
  const Vec d = q - p;
  const double len2 = dot(d, d);
  if (!(len2 > 0.0)) return;
  auto add = [&](double t) {
    if (t > 0.0 && t < 1.0) ts->push_back(t);
  };
  const Vec edges[2][2] = {{o.c, o.p1}, {o.c, o.p2}};
  for (const auto& e : edges) {
    const Vec ed = e[1] - e[0];
    const double denom = cross(d, ed);
    if (std::abs(denom) > 1e-14 * std::sqrt(len2 * dot(ed, ed))) {
      const Vec w = e[0] - p;
      const double t = cross(w, ed) / denom;
      const double s = cross(w, d) / denom;
      if (s >= -1e-9 && s <= 1.0 + 1e-9) add(t);
    }
  }
  double t[2];
  const int n = lineCircle(p, d, o.c, o.r, t);
  for (int k = 0; k < n; ++k) {
    if (inWedge(o, p + t[k] * d, tol)) add(t[k]);
  }
  for (Vec v : {o.c, o.p1, o.p2}) {
    const double tv = dot(v - p, d) / len2;
    const Vec proj = p + tv * d;
    const Vec off = v - proj;
    if (dot(off, off) < tol * tol) add(tv);
  }
}

// Split angles of the arc piece of sector s against sector o.
void arcSplits(const Sector& s, const Sector& o, double tol, std::vector<double>* as) {
  auto add = [&](Vec point) {
    const double a = angleFrom(s.a1, point - s.c);
    if (a > s.a1 && a < s.a2) as->push_back(a);
  };
  for (const Vec* e : {&o.p1, &o.p2}) {
    const Vec ed = *e - o.c;
    double t[2];
    const int n = lineCircle(o.c, ed, s.c, s.r, t);
    for (int k = 0; k < n; ++k) {
      if (t[k] >= -1e-9 && t[k] <= 1.0 + 1e-9) add(o.c + t[k] * ed);
    }
  }
  const Vec cc = o.c - s.c;
  const double dist = std::sqrt(dot(cc, cc));
  if (dist > tol && dist <= s.r + o.r && dist >= std::abs(s.r - o.r)) {
    const double a = (s.r * s.r - o.r * o.r + dist * dist) / (2.0 * dist);
    const double cosd = std::min(1.0, std::max(-1.0, a / s.r));
    const double base = std::atan2(cc.y, cc.x);
    const double delta = std::acos(cosd);
    for (double b : {base + delta, base - delta}) {
      const Vec point = s.c + s.r * unit(b);
      if (inWedge(o, point, tol)) add(point);
    }
  }
  for (Vec v : {o.c, o.p1, o.p2}) {
    const Vec dv = v - s.c;
    if (std::abs(std::sqrt(dot(dv, dv)) - s.r) < tol) add(v);
  }
}

// A piece of sector i's boundary lies on the union's boundary when the point just outside it
// is in no other sector. Where two sectors share a boundary piece with the same orientation
// (identical cones), only the lower index keeps it: hence the inner-point test against j < i.
bool onUnionBoundary(const std::vector<Sector>& sectors, const std::vector<int>& neighbours, int i,
                     Vec outside, Vec inside) {
  for (int j : neighbours) {
    if (strictlyInside(sectors[j], outside)) return false;
    if (j < i && strictlyInside(sectors[j], inside)) return false;
  }
  return true;
}

void uniqueSorted(std::vector<double>* v) {
  std::sort(v->begin(), v->end());
  v->erase(std::unique(v->begin(), v->end()), v->end());
}

// The sector of cone t with radius r, its apex relative to `origin`. The yaw is first reduced to
// [-pi, pi]: a finite but huge yaw would otherwise lose the aperture to rounding (a1 + aperture ==
// a1) and send angleFrom() adding 2 pi forever.
Sector makeSector(const SonarTransducer& t, double r, Vec origin) {
  Sector s;
  s.c = {t.x - origin.x, t.y - origin.y};
  s.r = r;
  s.a1 = std::remainder(t.yaw, kTwoPi) - 0.5 * t.aperture;
  s.a2 = s.a1 + t.aperture;
  s.u1 = unit(s.a1);
  s.u2 = unit(s.a2);
  s.p1 = s.c + r * s.u1;
  s.p2 = s.c + r * s.u2;
  boundSector(&s);
  return s;
}

// Adds the area and perimeter of the union of one connected group of sectors (Green's theorem
// over the boundary pieces of each sector that lie outside every other sector) to *out.
void traceUnion(const std::vector<Sector>& sectors, const std::vector<std::vector<int>>& neighbours,
                SectorUnion* out) {
  double scale = 1.0;
  for (const Sector& s : sectors) scale = std::max(scale, std::max(std::abs(s.c.x), std::abs(s.c.y)) + s.r);
  // delta: offset of the inside/outside probes from a boundary piece; tol: distance under
  // which a vertex counts as lying on a piece. Both far above rounding (1e-16 * scale) and far
  // below any real geometry.
  const double delta = 1e-9 * scale;
  const double tol = 1e-10 * scale;
  const double min_piece = 1e-12 * scale;

  std::vector<double> splits;
  double area2 = 0.0;
  const int m = static_cast<int>(sectors.size());
  for (int i = 0; i < m; ++i) {
    const Sector& s = sectors[i];
    // The two straight edges, counter-clockwise: apex -> p1, then p2 -> apex.
    const Vec edges[2][2] = {{s.c, s.p1}, {s.p2, s.c}};
    for (const auto& e : edges) {
      const Vec p = e[0], q = e[1];
      const Vec d = q - p;
      const double len = std::sqrt(dot(d, d));
      splits.assign({0.0, 1.0});
      for (int j : neighbours[i]) segmentSplits(p, q, sectors[j], tol, &splits);
      uniqueSorted(&splits);
      const Vec normal = {d.y / len, -d.x / len};  // outward: the interior is on the left
      for (std::size_t k = 0; k + 1 < splits.size(); ++k) {
        const double t0 = splits[k], t1 = splits[k + 1];
        if ((t1 - t0) * len < min_piece) continue;
        const Vec mid = p + (0.5 * (t0 + t1)) * d;
        if (!onUnionBoundary(sectors, neighbours[i], i, mid + delta * normal, mid - delta * normal)) continue;
        const Vec a = p + t0 * d, b = p + t1 * d;
        area2 += cross(a, b);
        out->perimeter += (t1 - t0) * len;
      }
    }
    splits.assign({s.a1, s.a2});
    for (int j : neighbours[i]) arcSplits(s, sectors[j], tol, &splits);
    uniqueSorted(&splits);
    for (std::size_t k = 0; k + 1 < splits.size(); ++k) {
      const double b0 = splits[k], b1 = splits[k + 1];
      if ((b1 - b0) * s.r < min_piece) continue;
      const Vec radial = unit(0.5 * (b0 + b1));
      const Vec mid = s.c + s.r * radial;
      if (!onUnionBoundary(sectors, neighbours[i], i, mid + delta * radial, mid - delta * radial)) continue;
      // Green: the integral of x dy - y dx along the arc c + r (cos b, sin b), b0 -> b1.
      area2 += s.r * s.r * (b1 - b0) +
               s.r * (s.c.x * (std::sin(b1) - std::sin(b0)) - s.c.y * (std::cos(b1) - std::cos(b0)));
      out->perimeter += (b1 - b0) * s.r;
    }
  }
  out->area += std::max(0.0, 0.5 * area2);
}

}  // namespace

RangeCounts& RangeCounts::operator+=(const RangeCounts& o) {
  total += o.total;
  returns += o.returns;
  no_return += o.no_return;
  nan += o.nan;
  pos_inf += o.pos_inf;
  neg_inf += o.neg_inf;
  below_min += o.below_min;
  above_max += o.above_max;
  dropped += o.dropped;
  return *this;
}

ScanGeometryStatus checkScanGeometry(double angle_min, double angle_max, double angle_increment,
                                     std::size_t size) {
  if (size == 0) return ScanGeometryStatus::kEmpty;
  if (!std::isfinite(angle_min) || !std::isfinite(angle_max) || !std::isfinite(angle_increment)) {
    return ScanGeometryStatus::kNonFiniteAngle;
  }
  const double inc = std::abs(angle_increment);
  if (inc < kMinIncrement) return ScanGeometryStatus::kZeroIncrement;
  const double expected = std::round((angle_max - angle_min) / angle_increment) + 1.0;
  if (std::abs(expected - static_cast<double>(size)) > 1.0) return ScanGeometryStatus::kInconsistentSize;
  if (static_cast<double>(size - 1) * inc > kTwoPi + 0.5 * inc) return ScanGeometryStatus::kFieldOfViewTooLarge;
  if (angle_increment < 0.0) return ScanGeometryStatus::kNegativeIncrement;
  return ScanGeometryStatus::kOk;
}

const char* toString(ScanGeometryStatus status) {
  switch (status) {
    case ScanGeometryStatus::kOk: return "ok";
    case ScanGeometryStatus::kEmpty: return "empty";
    case ScanGeometryStatus::kNonFiniteAngle: return "non_finite_angle";
    case ScanGeometryStatus::kZeroIncrement: return "zero_increment";
    case ScanGeometryStatus::kNegativeIncrement: return "negative_increment";
    case ScanGeometryStatus::kInconsistentSize: return "inconsistent_size";
    case ScanGeometryStatus::kFieldOfViewTooLarge: return "field_of_view_too_large";
    case ScanGeometryStatus::kBadRangeLimits: return "bad_range_limits";
  }
  return "unknown";
}

double laserMaxFreeArea(double field_of_view, double max_range) {
  if (!std::isfinite(field_of_view) || !std::isfinite(max_range)) return 0.0;
  return 0.5 * max_range * max_range * std::min(std::abs(field_of_view), kTwoPi);
}

std::string LaserFreeAreaCalculator::Params::validate() const {
  if (!std::isfinite(max_range) || max_range < 0.0 || max_range > kMaxRange)
    return "max_range must be in [0, 3.4e38] m (0 = the scan's range_max)";
  if (min_valid_beams < 2) return "min_valid_beams must be >= 2";
  if (!(min_valid_fraction >= 0.0 && min_valid_fraction <= 1.0)) return "min_valid_fraction must be in [0, 1]";
  if (min_returns < 0) return "min_returns must be >= 0";
  if (!(jump_threshold > 0.0) || !std::isfinite(jump_threshold)) return "jump_threshold must be > 0";
  if (!std::isfinite(place_range) || place_range < 0.0 || place_range > kMaxRange)
    return "place_range must be in [0, 3.4e38] m (0 = off: max_range)";
  return "";
}

LaserFreeArea LaserFreeAreaCalculator::compute(const LaserScanView& scan) const {
  LaserFreeArea out;
  out.counts.total = scan.size;
  const std::size_t n = scan.ranges ? scan.size : 0;
  if (n == 0) {
    out.geometry = ScanGeometryStatus::kEmpty;
    return out;
  }
  if (!std::isfinite(scan.angle_min) || !std::isfinite(scan.angle_increment)) {
    out.geometry = ScanGeometryStatus::kNonFiniteAngle;
    out.counts.dropped = n;
    return out;
  }
  const double inc = std::abs(scan.angle_increment);
  if (inc < kMinIncrement) {
    out.geometry = ScanGeometryStatus::kZeroIncrement;
    out.counts.dropped = n;
    return out;
  }
  if (static_cast<double>(n - 1) * inc > kTwoPi + 0.5 * inc) {
    out.geometry = ScanGeometryStatus::kFieldOfViewTooLarge;
    out.counts.dropped = n;
    return out;
  }
  if (!std::isfinite(scan.range_min) || !std::isfinite(scan.range_max) || !(scan.range_max > 0.0) ||
      scan.range_min > scan.range_max || scan.range_max > kMaxRange) {
    out.geometry = ScanGeometryStatus::kBadRangeLimits;
    out.counts.dropped = n;
    return out;
  }
  if (scan.angle_increment < 0.0) out.geometry = ScanGeometryStatus::kNegativeIncrement;

  const double cap = params_.max_range > 0.0 ? params_.max_range : scan.range_max;
  const double place = params_.place_range > 0.0 ? std::min(params_.place_range, cap) : cap;
  out.max_range = cap;
  out.place_range = place;
  const bool full_circle = static_cast<double>(n + 1) * inc >= kTwoPi * (1.0 - 1e-9);
  const double cos_inc = std::cos(inc);
  const double sin_inc = std::sin(inc);

  RangeMoments moments, jump_moments;
  FanMoments fan;
  double area2 = 0.0;  // twice the area
  double perimeter = 0.0;
  std::size_t jumps = 0, pairs = 0, capped = 0;
  bool have_prev = false;
  std::size_t first_i = 0, prev_i = 0;
  double first_r = 0.0, prev_r = 0.0;
  double first_x = 0.0, first_y = 0.0;  // end point of beam first_i [m]
  double prev_x = 0.0, prev_y = 0.0;  // end point of beam prev_i, bearing prev_i * inc [m]

  // Fan triangle / chord between used beams i < j with ranges ri, rj; (xi, yi), (xj, yj) their
  // end points (bearings from beam 0: the shape is rotation invariant).
  // The pair spans the angle gap >= 0 (its sine and cosine s, c); a gap of pi or more goes
  // through the origin, which keeps the polygon simple.
  auto joinGap = [&](double gap, double s, double c, double ri, double xi, double yi, double rj, double xj, double yj) {
    if (gap >= kPi) {
      perimeter += ri + rj;
      return;
    }
    area2 += ri * rj * s;
    perimeter += std::sqrt(std::max(0.0, ri * ri + rj * rj - 2.0 * ri * rj * c));
    fan.add(xi, yi, xj, yj);
  };
  auto join = [&](std::size_t i, double ri, double xi, double yi, std::size_t j, double rj, double xj, double yj) {
    const std::size_t steps = j - i;
    if (steps == 1) {  // the common case: no trigonometry per pair
      joinGap(inc, sin_inc, cos_inc, ri, xi, yi, rj, xj, yj);
    } else {
      const double gap = static_cast<double>(steps) * inc;
      joinGap(gap, std::sin(gap), std::cos(gap), ri, xi, yi, rj, xj, yj);
    }
  };

  // Bearing i * inc as (cos, sin), rotated by one increment per beam and recomputed every 64
  // beams: two trigonometric calls per beam tripled the cost of a scan (22 -> 60 us for 361
  // beams); the rotation's rounding grows by ~1e-16 per step, so stays below 1e-14.
  double bearing_cos = 1.0, bearing_sin = 0.0;
  RangeCounts& k = out.counts;
  for (std::size_t i = 0; i < n; ++i) {
    if (i % 64 == 0) {
      bearing_cos = std::cos(static_cast<double>(i) * inc);
      bearing_sin = std::sin(static_cast<double>(i) * inc);
    } else {
      const double c = bearing_cos * cos_inc - bearing_sin * sin_inc;
      bearing_sin = bearing_sin * cos_inc + bearing_cos * sin_inc;
      bearing_cos = c;
    }
    const double r = scan.ranges[i];
    double used;
    if (!classifyReading(r, scan.range_min, scan.range_max, cap, params_.nan_is_no_return, &k, &used)) continue;
    if (used >= place) {
      used = place;
      ++capped;
    }
    const double x = used * bearing_cos, y = used * bearing_sin;
    moments.add(used);
    if (have_prev) {
      join(prev_i, prev_r, prev_x, prev_y, i, used, x, y);
      ++pairs;
      const double jump = std::abs(used - prev_r);
      jump_moments.add(jump);
      if (jump > params_.jump_threshold) ++jumps;
    } else {
      first_i = i;
      first_r = used;
      first_x = x;
      first_y = y;
      have_prev = true;
    }
    prev_i = i;
    prev_r = used;
    prev_x = x;
    prev_y = y;
  }

  const std::size_t used_count = k.used();
  const bool enough = used_count >= requiredCount(params_.min_valid_beams, params_.min_valid_fraction, n) &&
                      k.returns >= static_cast<std::size_t>(params_.min_returns);
  if (!enough) {
    clearScalars(&out);
    return out;
  }
  if (full_circle) {
    // Across the end of the array: from beam prev_i on to beam first_i one turn later. That gap is
    // what the turn leaves, not a whole number of increments: drivers give n inc = 2 pi, or
    // (n - 1) inc = 2 pi with the last beam repeating the first (a gap of 0: no area).
    const double gap = std::max(0.0, kTwoPi - static_cast<double>(prev_i - first_i) * inc);
    joinGap(gap, std::sin(gap), std::cos(gap), prev_r, prev_x, prev_y, first_r, first_x, first_y);
  } else {
    perimeter += prev_r + first_r;
  }

  out.usable = true;
  out.area = std::max(0.0, 0.5 * area2);
  out.perimeter = perimeter;
  out.compactness = clampCompactness(out.area, perimeter);
  out.range_mean = moments.mean;
  out.range_std = moments.stddev();
  out.max_range_ratio = static_cast<double>(k.no_return) / static_cast<double>(used_count);
  out.discontinuity_ratio = pairs > 0 ? static_cast<double>(jumps) / static_cast<double>(pairs) : 0.0;
  out.jump_mean = std::min(place, jump_moments.mean);
  out.jump_std = std::min(0.5 * place, jump_moments.stddev());
  out.capped_ratio = static_cast<double>(capped) / static_cast<double>(used_count);
  fan.shape(place, &out);
  return out;
}

SectorUnion sectorUnion(const std::vector<SonarTransducer>& cones, const std::vector<double>& radii) {
  SectorUnion out;
  // The usable cones, each relative to its own apex (its size, not its position, sets the
  // rounding of its box), and the apexes: only to find which sectors can touch.
  std::vector<std::size_t> cone_of;
  std::vector<Sector> own;
  std::vector<Vec> apex;
  const std::size_t n = std::min(cones.size(), radii.size());
  for (std::size_t k = 0; k < n; ++k) {
    const SonarTransducer& t = cones[k];
    const double r = radii[k];
    if (!(r > 0.0) || !(r <= kMaxSonarRange) || !std::isfinite(t.x) || !std::isfinite(t.y) ||
        !std::isfinite(t.yaw) || !(t.aperture > 0.0) || !(t.aperture <= kPi)) {
      continue;
    }
    own.push_back(makeSector(t, r, {t.x, t.y}));
    apex.push_back({t.x, t.y});
    cone_of.push_back(k);
  }
  const int m = static_cast<int>(own.size());
  std::vector<std::vector<int>> neighbours(m);
  for (int i = 0; i < m; ++i) {
    for (int j = i + 1; j < m; ++j) {
      const Sector &a = own[i], &b = own[j];
      // Box of b seen from a's apex; the slack covers the rounding of the boxes and of d. Apexes
      // too far apart for d to be finite (+-1.8e308) are not neighbours.
      const Vec d = apex[j] - apex[i];
      if (!std::isfinite(d.x) || !std::isfinite(d.y)) continue;
      // (max, not |d.x| + |d.y|: that sum overflows for apexes near +-1.8e308 on both axes)
      const double slack = 1e-10 * std::max({1.0, a.r, b.r}) + 1e-15 * std::max(std::abs(d.x), std::abs(d.y));
      if (a.lo.x <= d.x + b.hi.x + slack && d.x + b.lo.x <= a.hi.x + slack && a.lo.y <= d.y + b.hi.y + slack &&
          d.y + b.lo.y <= a.hi.y + slack) {
        neighbours[i].push_back(j);
        neighbours[j].push_back(i);
      }
    }
  }

  // Sectors of different connected components of the overlap graph are disjoint, so the union's
  // area and perimeter are sums over the components. Each component is traced in its own frame
  // (origin at its first apex) with tolerances of its own size: Green's theorem is translation
  // invariant for closed boundaries, and so one cone placed far away (a corrupt pose in a log)
  // can neither overflow the cross products of the others nor blur their geometry with a
  // tolerance sized for its distance.
  std::vector<bool> visited(m, false);
  std::vector<int> members, local_index(m, -1);
  for (int first = 0; first < m; ++first) {
    if (visited[first]) continue;
    members.assign({first});
    visited[first] = true;
    for (std::size_t q = 0; q < members.size(); ++q) {
      for (int j : neighbours[members[q]]) {
        if (!visited[j]) {
          visited[j] = true;
          members.push_back(j);
        }
      }
    }
    // Index order inside the component: onUnionBoundary breaks ties between identical cones by it.
    std::sort(members.begin(), members.end());
    const Vec origin = apex[members.front()];
    std::vector<Sector> sectors;
    std::vector<std::vector<int>> local_neighbours(members.size());
    for (std::size_t a = 0; a < members.size(); ++a) local_index[members[a]] = static_cast<int>(a);
    for (std::size_t a = 0; a < members.size(); ++a) {
      const std::size_t k = cone_of[members[a]];
      sectors.push_back(makeSector(cones[k], radii[k], origin));
      for (int j : neighbours[members[a]]) local_neighbours[a].push_back(local_index[j]);
    }
    traceUnion(sectors, local_neighbours, &out);
  }
  return out;
}

std::string SonarFreeAreaCalculator::Params::validate() const {
  if (transducers.empty()) return "no sonar transducers";
  for (std::size_t k = 0; k < transducers.size(); ++k) {
    const SonarTransducer& t = transducers[k];
    const std::string which = "transducer " + std::to_string(k) + ": ";
    if (!std::isfinite(t.x) || !std::isfinite(t.y) || !std::isfinite(t.yaw)) return which + "non-finite pose";
    if (!(t.aperture > 0.0 && t.aperture <= kPi)) return which + "aperture must be in (0, pi] rad";
    if (!std::isfinite(t.min_range) || t.min_range < 0.0) return which + "min_range must be >= 0";
    if (!std::isfinite(t.max_range) || !(t.max_range > t.min_range)) return which + "max_range must exceed min_range";
    if (t.max_range > kMaxSonarRange) return which + "max_range must be at most 1000 m";
  }
  if (min_valid_transducers < 1) return "min_valid_transducers must be >= 1";
  if (!(min_valid_fraction >= 0.0 && min_valid_fraction <= 1.0)) return "min_valid_fraction must be in [0, 1]";
  return "";
}

double SonarFreeAreaCalculator::maxRange() const {
  double r = 0.0;
  for (const SonarTransducer& t : params_.transducers) {
    if (std::isfinite(t.max_range)) r = std::max(r, t.max_range);
  }
  return r;
}

double SonarFreeAreaCalculator::maxArea() const {
  std::vector<double> radii;
  radii.reserve(params_.transducers.size());
  for (const SonarTransducer& t : params_.transducers) radii.push_back(t.max_range);
  return sectorUnion(params_.transducers, radii).area;
}

SonarFreeArea SonarFreeAreaCalculator::compute(const std::vector<double>& ranges) const {
  SonarFreeArea out;
  out.max_range = maxRange();
  RangeCounts& k = out.counts;
  k.total = ranges.size();
  const std::vector<SonarTransducer>& ring = params_.transducers;
  if (ranges.size() != ring.size() || ring.empty()) {
    k.dropped = ranges.size();
    return out;
  }
  std::vector<double> radii(ring.size(), 0.0);
  RangeMoments moments;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    const double r = ranges[i];
    const SonarTransducer& t = ring[i];
    double used;
    if (!classifyReading(r, t.min_range, t.max_range, t.max_range, params_.nan_is_no_echo, &k, &used)) continue;
    radii[i] = used;
    moments.add(used);
  }
  const std::size_t used_count = k.used();
  if (used_count == 0 ||
      used_count < requiredCount(params_.min_valid_transducers, params_.min_valid_fraction, ring.size())) {
    clearScalars(&out);
    return out;
  }
  const SectorUnion u = sectorUnion(ring, radii);
  out.usable = true;
  out.area = u.area;
  out.perimeter = u.perimeter;
  out.compactness = clampCompactness(u.area, u.perimeter);
  out.range_mean = moments.mean;
  out.range_std = moments.stddev();
  out.max_range_ratio = static_cast<double>(k.no_return) / static_cast<double>(used_count);
  return out;
}

namespace {
// A point's distance from its transducer within kNoEchoTolerance below max_range is max_range (no
// echo). RosAria publishes a silent transducer as the point max_range along its axis, in float32
// robot-centre coordinates: its distance comes back as max_range +- ~1e-6 m.
double atMaxRange(double range, double max_range) {
  return range < max_range && range >= max_range - SonarFreeAreaCalculator::kNoEchoTolerance ? max_range : range;
}
}  // namespace

SonarAssignment SonarFreeAreaCalculator::assignEchoes(const std::vector<Point2>& points) const {
  const std::vector<SonarTransducer>& ring = params_.transducers;
  SonarAssignment out;
  out.points = points.size();
  if (points.empty()) {
    out.empty = true;
    return out;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  out.ranges.assign(ring.size(), inf);

  // Bearing of p seen from t, relative to t's axis, in (-pi, pi].
  auto offset = [](const SonarTransducer& t, double dx, double dy) {
    return std::remainder(std::atan2(dy, dx) - t.yaw, kTwoPi);
  };

  if (points.size() == ring.size()) {
    out.by_index = true;
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const SonarTransducer& t = ring[i];
      const Point2& p = points[i];
      if (std::isnan(p.x) || std::isnan(p.y)) {
        ++out.non_finite;
        out.ranges[i] = nan;
        continue;
      }
      if (std::isinf(p.x) || std::isinf(p.y)) {  // drivers that mark silence with infinite points
        ++out.non_finite;
        continue;
      }
      const double dx = p.x - t.x, dy = p.y - t.y;
      out.ranges[i] = atMaxRange(std::hypot(dx, dy), t.max_range);
      ++out.assigned;
      // A zero-length echo has no bearing; anything else should lie in its own cone, else the
      // configured geometry (order, direction, frame) is probably wrong.
      if (out.ranges[i] > 0.0 && std::abs(offset(t, dx, dy)) > 0.5 * t.aperture + 1e-6) ++out.outside_cones;
    }
    return out;
  }

  std::vector<bool> taken(ring.size(), false);
  for (const Point2& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
      ++out.non_finite;
      continue;
    }
    int best = -1;
    double best_offset = inf;
    double best_range = inf;
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const SonarTransducer& t = ring[i];
      const double dx = p.x - t.x, dy = p.y - t.y;
      const double off = std::abs(offset(t, dx, dy));
      if (off > 0.5 * t.aperture + 1e-6 || off >= best_offset) continue;
      best = static_cast<int>(i);
      best_offset = off;
      best_range = atMaxRange(std::hypot(dx, dy), t.max_range);
    }
    if (best < 0) {
      ++out.outside_cones;
      continue;
    }
    if (taken[best]) {
      // The transducer reports its first (closest) echo; the farther point is shadowed.
      ++out.shadowed;
      if (best_range < out.ranges[best]) out.ranges[best] = best_range;
      continue;
    }
    taken[best] = true;
    out.ranges[best] = best_range;
    ++out.assigned;
  }
  return out;
}

RangeSweepAssembler::RangeSweepAssembler(std::size_t transducers)
    : sweep_(transducers, -std::numeric_limits<double>::infinity()), seen_(transducers, false) {}

void RangeSweepAssembler::flush(std::vector<RangeSweep>* done) {
  done->push_back({sweep_, stamp_});
  std::fill(sweep_.begin(), sweep_.end(), -std::numeric_limits<double>::infinity());
  std::fill(seen_.begin(), seen_.end(), false);
  stamp_ = 0.0;
}

void RangeSweepAssembler::add(std::size_t index, double stamp, double range, double max_range,
                              std::vector<RangeSweep>* done) {
  if (index >= sweep_.size()) return;
  if (seen_[index]) flush(done);
  if (std::isfinite(range) && range >= max_range) range = std::numeric_limits<double>::infinity();  // no echo
  sweep_[index] = range;
  seen_[index] = true;
  stamp_ = std::max(stamp_, stamp);
  if (std::all_of(seen_.begin(), seen_.end(), [](bool s) { return s; })) flush(done);
}

}  // namespace core
}  // namespace topo_em

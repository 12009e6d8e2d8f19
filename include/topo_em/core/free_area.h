// Free area seen by one range-sensor reading: the per-reading quantity behind the paper's
// features ("the mean and the variance of the free-area measured by the laser and by the
// sonars", section 4). Eigen-free, STL only.
//
// Laser: the area of the star-shaped polygon whose vertices are the beam end points, ordered
// by bearing, around the sensor origin (a fan of triangles origin -> e_i -> e_j, each
// 0.5 r_i r_j sin(theta_j - theta_i)). Beams without a return count at the maximum range.
//
// Sonar: the area of the union of the transducer cones, each a circular sector with its apex
// at the transducer, radius = the echo range (no echo: the transducer's maximum range) and
// aperture = the cone angle. The union is computed exactly (Green's theorem over the parts of
// each sector's boundary that lie outside every other sector), not by sampling.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace topo_em {
namespace core {

/// A non-owning view of one planar laser scan, as sensor_msgs/LaserScan holds it.
/// Beam i has bearing angle_min + i * angle_increment in the sensor frame.
struct LaserScanView {
  double angle_min = 0.0;        ///< bearing of beam 0 [rad]
  double angle_increment = 0.0;  ///< bearing step between beams [rad]; < 0 for clockwise scans
  double range_min = 0.0;        ///< shortest valid range [m]
  double range_max = 0.0;        ///< longest valid range [m]
  const float* ranges = nullptr;  ///< beam ranges [m], `size` values
  std::size_t size = 0;           ///< number of beams
};

/// What is wrong with a scan's angular description (LaserScan's angle_min/max/increment and
/// the ranges array); the nodelet counts and logs each kind.
enum class ScanGeometryStatus {
  kOk,
  kEmpty,                  ///< no beams
  kNonFiniteAngle,         ///< angle_min, angle_max or angle_increment is NaN/Inf
  kZeroIncrement,          ///< |angle_increment| too small to define bearings
  kNegativeIncrement,      ///< clockwise scan: usable (the area is mirror-invariant), but flagged
  kInconsistentSize,       ///< size differs from round((angle_max - angle_min) / increment) + 1 by more than 1
  kFieldOfViewTooLarge,    ///< (size - 1) * |increment| exceeds 2 pi by more than half an increment
  kBadRangeLimits,         ///< range_min/range_max non-finite, range_max <= 0 or range_min > range_max (compute() only)
};

/// Checks the LaserScan convention size == round((angle_max - angle_min) / increment) + 1,
/// tolerating one beam either way (drivers differ on whether angle_max is the last beam).
ScanGeometryStatus checkScanGeometry(double angle_min, double angle_max, double angle_increment,
                                     std::size_t size);
/// "ok", "empty", "non_finite_angle", ... : stable names for counters and /diagnostics keys.
const char* toString(ScanGeometryStatus status);

/// Per-category counts of the readings of one scan or ring (each reading is in exactly one).
struct RangeCounts {
  std::size_t total = 0;      ///< readings in the message
  std::size_t returns = 0;    ///< finite, in [range_min, range_max] and below the cap: used as measured
  std::size_t no_return = 0;  ///< counted at the maximum range: +Inf, above range_max, NaN when
                              ///< treated as no return, or beyond the max_range cap
  std::size_t nan = 0;        ///< of which NaN (included in no_return or in dropped, per params)
  std::size_t pos_inf = 0;    ///< of which +Inf (REP 117: no return; always in no_return)
  std::size_t neg_inf = 0;    ///< -Inf (REP 117: too close): dropped
  std::size_t below_min = 0;  ///< finite, < range_min (or negative): dropped
  std::size_t above_max = 0;  ///< finite, > range_max: no return (e.g. SICK's 81.91 m code)
  std::size_t dropped = 0;    ///< readings not used at all (neg_inf + below_min + NaN if dropped)

  /// Readings that define the free region (returns + no_return).
  std::size_t used() const { return returns + no_return; }
  RangeCounts& operator+=(const RangeCounts& o);
};

/// The per-reading scalars the feature registry turns into windowed features. Every field is
/// finite whatever the input; when usable is false the values are 0 and must not be used.
///
/// Laser readings with a place cap (LaserFreeAreaCalculator::Params::place_range): every
/// geometric scalar (area, perimeter, compactness, range statistics, discontinuities, jumps,
/// shape) is computed from the ranges capped at place_range; max_range_ratio and the counts
/// still say what the sensor returned (the cap at max_range).
struct FreeAreaReading {
  bool usable = false;             ///< enough valid readings (see the params' min_valid_*)
  double area = 0.0;               ///< free area [m^2]
  double perimeter = 0.0;          ///< perimeter of the free region [m]
  double compactness = 0.0;        ///< 4 pi area / perimeter^2 [1], 1 for a disc, in [0, 1]
  double range_mean = 0.0;         ///< mean of the used ranges, no return at max range [m]
  double range_std = 0.0;          ///< population std of the used ranges [m]
  double max_range_ratio = 0.0;    ///< no_return / used [1]
  double discontinuity_ratio = 0.0;  ///< laser only: share of neighbouring used beams whose
                                     ///< ranges differ by more than the jump threshold [1]
  double max_range = 0.0;          ///< the range no-return readings were counted at [m]
  // Scan geometry (laser only; 0 for sonar), in the spirit of Mozos et al. 2005.
  double place_range = 0.0;        ///< the place cap the geometric scalars used [m] (<= max_range)
  double jump_mean = 0.0;          ///< mean |r_i - r_j| over neighbouring used beams [m], in [0, place_range]
  double jump_std = 0.0;           ///< population std of those jumps [m], in [0, place_range / 2]
  double capped_ratio = 0.0;       ///< share of used beams at the place cap (no return, or a return at
                                   ///< or beyond place_range) [1]; = max_range_ratio without a place cap
  /// The free polygon has an area to take moments of (> 1e-9 place_range^2): when false (every
  /// end point at the sensor, or on one line through it) elongation and centroid_distance are
  /// 0 and undefined, and the feature registry leaves them out of its windows (and counts it).
  bool shape_defined = false;
  double elongation = 0.0;         ///< 1 - sqrt(lambda_min / lambda_max) of the free polygon's second
                                   ///< central area moments [1], in [0, 1]: 0 for a disc or a square,
                                   ///< 1 - b / a for an a x b rectangle (a >= b)
  double centroid_distance = 0.0;  ///< distance of the free polygon's centroid from the sensor [m],
                                   ///< in [0, place_range]
  RangeCounts counts;
  ScanGeometryStatus geometry = ScanGeometryStatus::kOk;  ///< laser only
};

/// The laser free area of one scan ("laser" in the paper).
using LaserFreeArea = FreeAreaReading;
/// The sonar-ring free area of one set of echoes.
using SonarFreeArea = FreeAreaReading;

/// Upper bound of the laser free area: the sector of radius max_range over the field of view
/// (the polygon is inscribed in it) [m^2].
double laserMaxFreeArea(double field_of_view, double max_range);

/// Laser free area of a scan.
///
/// Which beams count how (REP 117 where it speaks):
///   finite r in [range_min, range_max]: a return at r if r < cap, else no return at the cap
///                                         (cap = Params::max_range if set, else range_max);
///   +Inf, finite r > range_max:           no return, counted at the cap;
///   NaN:                                  no return if nan_is_no_return (many drivers publish
///                                         NaN for "nothing seen"; REP 117 calls it an invalid
///                                         measurement, set false to follow it), else dropped;
///   -Inf, r < range_min:                  dropped (too close / invalid; so is the 0 some
///                                         drivers write for "no return", when range_min > 0):
///                                         the polygon goes straight from the previous used end
///                                         point to the next one.
/// Two used beams more than pi apart in bearing are joined through the sensor origin, so the
/// polygon stays simple and its area is never negative. A scan covering the full circle (at most
/// one beam short of it: (size + 1) |increment| >= 2 pi) is closed across the gap between its
/// last and first used beam; otherwise through the origin (an open fan, as a 180 degree scan).
/// Discretisation: a circular room of radius r seen from its centre by n beams over 360 degrees
/// gives the inscribed n-gon, (n/2) r^2 sin(2 pi / n), an underestimate of pi r^2 by the
/// relative error ~ 2 pi^2 / (3 n^2) (5.1e-5 for n = 360); walls between two beams are exact.
///
/// Place cap (Params::place_range): the features of a place should describe the place, not how
/// far the sensor happens to see down a corridor or through a door (no-return beams at 30-80 m
/// dominate the free area there). With place_range > 0 every used beam counts at
/// min(range, place_range) for the geometric scalars (area, polygon, range statistics, jumps,
/// shape); what is a return and what is not is still decided by max_range / range_max.
///
/// Shape (Mozos, Stachniss, Burgard 2005, "Supervised learning of places from range data using
/// AdaBoost": the ellipse axes of the polygon's central moments): the free polygon is the fan of
/// triangles above, so its area moments are exact sums over triangles (origin, p, q):
/// int x dA = c (p_x + q_x) / 6, int x^2 dA = c (p_x^2 + p_x q_x + q_x^2) / 12,
/// int x y dA = c (2 p_x p_y + p_x q_y + q_x p_y + 2 q_x q_y) / 24, with c = p_x q_y - q_x p_y.
/// Elongation is 1 - sqrt(lambda_min / lambda_max) of the central moment matrix: bounded in
/// [0, 1] (the ratio sqrt(lambda_max / lambda_min) is unbounded, infinite for a thin polygon,
/// no good as a Gaussian feature with physical bounds), and linear in the aspect ratio of a
/// rectangle (1 - b / a), which spreads long corridors (1 - (b / a)^2 would crowd them at 1).
/// Both shape scalars are rotation and mirror invariant (the bearings are taken from beam 0).
class LaserFreeAreaCalculator {
 public:
  struct Params {
    double max_range = 0.0;        ///< cap [m]: ranges beyond it (and no returns) count at it; 0 = the scan's range_max
    /// Place cap [m]: for the geometric scalars every used beam counts at min(range, place_range)
    /// (no returns too), while max_range still decides what is a return. 0 = off (the cap is
    /// max_range, or range_max); a value above that cap is the same as off.
    double place_range = 0.0;
    int min_valid_beams = 10;      ///< fewer used beams: not usable
    double min_valid_fraction = 0.5;  ///< fewer used beams than this share of the scan: not usable [1]
    int min_returns = 1;           ///< fewer real returns: not usable (an all-no-return scan is
                                   ///< indistinguishable from a blind sensor)
    bool nan_is_no_return = true;  ///< see the class comment
    double jump_threshold = 0.5;   ///< range difference that makes a discontinuity [m]
    /// "" when consistent, else what is wrong.
    std::string validate() const;
  };

  LaserFreeAreaCalculator() = default;
  explicit LaserFreeAreaCalculator(const Params& params) : params_(params) {}
  const Params& params() const { return params_; }

  /// Never throws; bad geometry (empty, zero or non-finite increment, non-finite or
  /// inconsistent range_min/range_max, null ranges) gives usable = false with `geometry` set.
  /// A negative increment is processed (mirror image, same area) and flagged in `geometry`.
  LaserFreeArea compute(const LaserScanView& scan) const;

 private:
  Params params_;
};

/// One ultrasonic transducer of a ring, in the robot base frame.
struct SonarTransducer {
  double x = 0.0;          ///< position [m]
  double y = 0.0;          ///< position [m]
  double yaw = 0.0;        ///< axis bearing, counter-clockwise from +x [rad]
  double aperture = 0.0;   ///< full cone angle [rad], in (0, pi]
  double min_range = 0.0;  ///< shortest valid echo [m]
  double max_range = 0.0;  ///< longest echo; at or beyond it = no echo [m]
};

/// A 2D point (a sonar echo) in the base frame [m].
struct Point2 {
  double x = 0.0;
  double y = 0.0;
};

/// Echo points assigned to transducers.
struct SonarAssignment {
  std::vector<double> ranges;      ///< one per transducer [m] (+Inf = no echo), empty for an empty cloud
  std::size_t points = 0;          ///< points in the cloud
  std::size_t assigned = 0;        ///< points that set a transducer's range
  std::size_t outside_cones = 0;   ///< points in no cone (nearest-bearing mode: ignored; by-index mode: used, flagged)
  std::size_t non_finite = 0;      ///< NaN/Inf coordinates: ignored
  std::size_t shadowed = 0;        ///< a closer point in the same cone won
  bool by_index = false;           ///< point i was taken as transducer i's echo
  bool empty = false;              ///< the cloud had no points: no reading at all
};

/// Sonar-ring free area: the union of the cones truncated at their echoes.
///
/// Reading per transducer: finite r in [min_range, max_range): echo, sector radius r;
/// +Inf, r >= max_range, or NaN if nan_is_no_echo: no echo, radius max_range;
/// -Inf, r < min_range, or NaN otherwise: dropped, the transducer adds no free area (a
/// below-minimum echo is most often ringing or crosstalk, and the space it would describe is
/// tiny either way). The union area is exact up to floating-point rounding (tested against
/// analytic sectors and a seeded Monte Carlo estimate).
class SonarFreeAreaCalculator {
 public:
  /// assignEchoes(): a point this close below its transducer's max_range counts as at max_range
  /// (no echo) [m]. Far above float32 rounding at 5 m (~1e-6 m), far below a real echo's 1 mm
  /// resolution (ARIA reports whole millimetres).
  static constexpr double kNoEchoTolerance = 1e-4;

  struct Params {
    std::vector<SonarTransducer> transducers;  ///< the ring, in reading order
    int min_valid_transducers = 1;    ///< fewer used readings: not usable
    double min_valid_fraction = 0.5;  ///< fewer used readings than this share: not usable [1]
    bool nan_is_no_echo = true;       ///< NaN = no echo (true) or invalid (false)
    /// "" when consistent (at least one transducer, finite poses, aperture in (0, pi],
    /// 0 <= min_range < max_range), else what is wrong.
    std::string validate() const;
  };

  SonarFreeAreaCalculator() = default;
  explicit SonarFreeAreaCalculator(const Params& params) : params_(params) {}
  const Params& params() const { return params_; }

  /// ranges: one per transducer, in order [m]. A size mismatch gives usable = false (counted as
  /// total = ranges.size(), dropped = all). Never throws, never non-finite.
  SonarFreeArea compute(const std::vector<double>& ranges) const;

  /// Area of the union of all cones at maximum range [m^2]: the physical upper bound.
  double maxArea() const;
  /// Largest transducer max_range [m].
  double maxRange() const;

  /// Turns echo points (PointCloud / PointCloud2 in the base frame) into per-transducer ranges
  /// (the distance from the transducer to its point). When the point count equals the
  /// transducer count, point i is transducer i's echo (how RosAria and similar drivers publish,
  /// silent transducers as max-range points; NaN/Inf coordinates give a NaN/+Inf range; a
  /// distance within kNoEchoTolerance below max_range gives max_range, i.e. no echo).
  /// Otherwise each point goes to the transducer whose cone contains it with the smallest
  /// bearing offset |bearing from the transducer - yaw|, a transducer keeps its closest point,
  /// and a transducer with no point is silent (+Inf: drivers that omit silent transducers).
  /// An empty cloud is no reading: `empty` is set and `ranges` is empty, which compute()
  /// reports as unusable (counted, never a free area made up from silence).
  SonarAssignment assignEchoes(const std::vector<Point2>& points) const;

 private:
  Params params_;
};

/// Area [m^2] and perimeter [m] of the union of circular sectors (apex (x, y), heading yaw,
/// full aperture in (0, pi], radius >= 0; radius 0 contributes nothing). Exact up to rounding.
/// Exposed for tests and for the sonar bound.
struct SectorUnion {
  double area = 0.0;
  double perimeter = 0.0;
};
SectorUnion sectorUnion(const std::vector<SonarTransducer>& cones, const std::vector<double>& radii);

/// One ring reading assembled from Range messages.
struct RangeSweep {
  std::vector<double> ranges;  ///< one per transducer [m]; -Inf = did not report (adds no area)
  double stamp = 0.0;          ///< newest stamp of the sweep [s]
};

/// Groups Range messages into ring readings for the features nodelet and the offline tool alike: a sweep is
/// complete when every transducer reported, or closed early when a transducer reports twice
/// (the transducers that stayed silent then add no free area).
class RangeSweepAssembler {
 public:
  explicit RangeSweepAssembler(std::size_t transducers);
  /// One Range of transducer `index` (< transducers): range [m] (>= max_range = no echo), stamp [s].
  /// Appends the sweeps this completes (0, 1 or 2) to *done.
  void add(std::size_t index, double stamp, double range, double max_range, std::vector<RangeSweep>* done);

 private:
  void flush(std::vector<RangeSweep>* done);
  std::vector<double> sweep_;
  std::vector<bool> seen_;
  double stamp_ = 0.0;
};

}  // namespace core
}  // namespace topo_em

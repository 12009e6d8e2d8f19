// Expectation-Maximization for a Gaussian mixture with a fixed number of states N
// (paper section 3.1, eqs. 4 and 6-12), with missing features (the paper's "empty set").
// Eigen + STL only.
//
// Missing values: an observation is a row of a t x M matrix, a missing feature is quiet NaN
// (+-Inf is treated as missing and counted). The E-step uses the marginal Gaussian over the
// observed dimensions; the M-step uses the conditional expectation of the missing dimensions
// given the observed ones, E[x_m | x_o] = mu_m + R_mo R_oo^-1 (x_o - mu_o), and adds the
// conditional covariance R_mm - R_mo R_oo^-1 R_om to the scatter (Ghahramani & Jordan 1994,
// "Supervised learning from incomplete data via an EM approach"). With nothing missing this is
// plain EM. The M-step keeps the covariances in the structure EmParams::covariance_type says
// (full, diagonal, tied, tied-diagonal), each the exact maximiser of the expected complete-data
// log-likelihood under that constraint (em.cpp, Engine::mStep, with the equations).
//
// Usable values: EM uses an observed value when it is finite, |v| <= kMaxFeatureMagnitude and,
// when the sensor bounds are given (and usable, see usableFeatureBounds), no further than
// kOutOfRangeSpans spans (upper - lower) outside them; any other value is treated as missing
// and counted (EmReport::non_finite_values for +-Inf, out_of_range_values for the rest). A
// finite reading of 1e308 is no more a measurement than +Inf is, and kept it would break the
// arithmetic (its square overflows) or, only just representable, set the store's scale alone
// and squeeze every real place into one state.
//
// Numerics: EM runs on internally standardised data (per feature: minus the mean, divided by
// the standard deviation of the observed values; a constant or absent feature falls back to
// half the width of its sensor bounds), so features in m^2 and m^4 are equally well
// conditioned; parameters go in and come out in feature units. The E-step is done in the log
// domain (log-sum-exp), so responsibilities are never 0/0. After each M-step a covariance R is
// floored so that R >= D^2 (Loewner order) with D = diag(resolution), the smallest spread a
// state may have along each feature, in feature units: when R - D^2 is not positive definite,
// the eigenvalues of D^-1 R D^-1 below 1 are raised to 1 (and to 1e-12 of the largest, so that
// the matrix rebuilt from them stays factorisable in double). A state whose responsibilities sum to
// (almost) nothing keeps its previous mean and covariance. Every such intervention is counted
// in EmReport. A term exp(log w_ij - max_j log w_ij) below e^-70 is set to 0: it cannot change
// any sum, and it keeps the arithmetic out of the (slow) subnormal range.
//
// Speed: rows are processed in blocks of 256 by vectorised kernels (log-densities, log-sum-exp,
// delta, sufficient statistics as raw moments), complete rows straight from a column-major
// copy, incomplete ones per missing pattern with the pattern's marginal states. The kernels
// (em_kernels.h) are one body compiled for scalar, SSE2, AVX2 + FMA (twice: generic and
// AMD-Zen tuning) and AVX-512; the CPU's best is chosen at load time
// (TOPO_EM_EM_KERNEL=scalar|sse2|avx2|avx2_zen|avx512 forces one), so results are bit-for-bit
// deterministic for one kernel, and agree to rounding across kernels (FMA
// and the vector width order the arithmetic differently; after EM's iterations typically 1e-14
// relative, up to ~1e-11 for a nearly degenerate state: bench/run_em_sweep.sh).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/em_kernels.h"

namespace topo_em {
namespace core {

/// Largest magnitude of a value EM uses [feature units]. Why 1e100: the mixture is returned in
/// feature units, where a covariance or second moment is a square of a difference of two such
/// values, <= 4e200, and the sums forming them add up to 1e100 of those: all below the double
/// range (1.8e308). Standardisation itself then cannot overflow either (sums of values and of
/// squared deviations, EmData). A Mahalanobis distance in feature units may still overflow to
/// +Inf (a density of 0), which every caller treats as such.
constexpr double kMaxFeatureMagnitude = 1e100;
/// With sensor bounds, a value further than this many spans (upper - lower) below lower or
/// above upper is treated as missing [1]. The bounds are the sensor's physical limits, so a
/// reading even one span outside is corrupt; 10 keeps anything a calibration error or a
/// rounding could give, and limits how far one corrupt reading can stretch the store's scale.
constexpr double kOutOfRangeSpans = 10.0;
/// Narrowest usable sensor range upper - lower [feature units] (see kMinResolutionFraction).
constexpr double kMinFeatureSpan = 1e-100;
/// Range of EmParams::resolution_fraction [1].
///
/// Lower bound, derived. EM works in standardised units, where the floor of feature k is the
/// standard deviation f_k = max(f, r_k / s_k) >= f (s_k the feature's internal scale, f
/// resolution_fraction, r_k feature_resolution), and returns covariances in feature units,
/// where it is sigma_k = s_k f_k. The floor diag(f_k^2) (diag(sigma_k^2)) is positive definite
/// only if each square is a positive normal double: f_k, sigma_k >= sqrt(DBL_MIN) = 1.5e-154
/// (below, the square is subnormal, then 0: the fuzzer's f = 2.2e-308 squared to exactly 0,
/// and so did the covariance of a state of one observation). The first needs f >= 1.5e-154.
/// For the second, EmData takes s_k >= 1e-12 h_k (a spread below 1e-12 of the half width h_k =
/// (upper - lower) / 2 counts as constant and gets h_k itself), and usable bounds have h_k >=
/// kMinFeatureSpan / 2 (without bounds h_k = 1): sigma_k >= f 5e-113 for any bounds that
/// validate() allows, and f >= 3e-42 would do. The bound is set far higher by the other
/// condition for a usable floor, that it be resolvable in double next to the state's own spread:
/// the floored covariance is rebuilt as V diag(lambda) V^T, with an error ~M eps lambda_max
/// (~2e-15 for M = 10, lambda_max ~1, a state as wide as the data in standardised units); a
/// floor variance f^2 below that is lost in rounding and the Cholesky factorisation fails (for
/// the rare state much wider than the data the floor is raised to 1e-12 lambda_max besides).
/// f >= 1e-6 gives f^2 = 1e-12, ~450 times that error, and sigma_k >= 5e-119, sigma_k^2 >=
/// 2.5e-237, nowhere near underflow. Upper bound: a state 1e6 times wider than the data is
/// no longer a place; it keeps sigma_k^2 <= (1e6 x 2 kMaxFeatureMagnitude)^2 = 4e212 and the
/// floor in standardised units f^2 <= 1e12.
constexpr double kMinResolutionFraction = 1e-6;
constexpr double kMaxResolutionFraction = 1e6;

/// Whether lower/upper are usable sensor bounds for M = m features: sizes m, finite, |bound| <=
/// kMaxFeatureMagnitude, upper - lower >= kMinFeatureSpan. EmData and paperInitialisation
/// ignore bounds that are not (as if none were given); DynamicEmParams::validate() refuses them.
bool usableFeatureBounds(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, Eigen::Index m);

/// Whether EM uses the finite value v of a feature (see "Usable values" above): |v| <=
/// kMaxFeatureMagnitude and, when bounded (the feature's bounds are usable), lower -
/// kOutOfRangeSpans (upper - lower) <= v <= upper + kOutOfRangeSpans (upper - lower).
inline bool inUsableRange(double v, bool bounded, double lower, double upper) {
  if (!(std::abs(v) <= kMaxFeatureMagnitude)) return false;
  if (!bounded) return true;
  const double margin = kOutOfRangeSpans * (upper - lower);
  return v >= lower - margin && v <= upper + margin;
}

/// Structure of the states' covariances: the model size (issue 15 part 3). With M features and
/// N states a full covariance per state costs N M(M+1)/2 parameters, which a short log (~75
/// effective samples) cannot afford beyond one state once M reaches 6-10, and which fits
/// spurious correlations; the constrained types cost N M, M(M+1)/2 or M. How each M-step is
/// constrained, exactly: em.cpp (Engine::mStep).
enum class CovarianceType {
  Full,          ///< each state its own symmetric M x M R_j (the paper's eq. 9)
  Diagonal,      ///< each state its own diagonal R_j (features independent within a state)
  Tied,          ///< one full R shared by every state (the states differ in their means)
  TiedDiagonal,  ///< one diagonal R shared by every state
};
/// "full", "diagonal", "tied", "tied_diagonal" (the mapper's ~covariance_type, TopoMap::covariance_type).
std::string toString(CovarianceType type);
/// The type a toString() text names; false (and *type untouched) for any other text.
bool parseCovarianceType(const std::string& text, CovarianceType* type);

/// Parameters of the fixed-N EM (defaults are the ones the mapper uses).
struct EmParams {
  /// Structure every M-step keeps R_j in (see CovarianceType). The initial mixture of fit() is
  /// projected onto it first (diagonal: its diagonal; tied: the c_j-weighted mean of the R_j).
  CovarianceType covariance_type = CovarianceType::Full;
  /// Iteration cap; EmReport::hit_iteration_cap says when it stopped the run [iterations].
  int max_iterations = 500;
  /// L of eq. (11): delta compares w(k) with w(k-1) .. w(k-L) [iterations], >= 1.
  int stability_window = 3;
  /// Delta_delta of eq. (12), per observation: EM has stabilised when delta < this * t (0: never,
  /// run max_iterations).
  /// Eq. (12) sums over all t observations, so an absolute threshold would get tighter per
  /// observation as data accumulate and an online map would never stabilise [1].
  double delta_threshold = 1e-3;
  /// Smallest standard deviation a state may have along each feature [feature units], size M,
  /// or empty; each in (0, kMaxFeatureMagnitude]. Typically the sensor resolution carried
  /// through the feature extraction. One above kMaxResolutionFraction times the feature's
  /// internal scale acts as that many scales.
  Eigen::VectorXd feature_resolution;
  /// Resolution used where feature_resolution is empty or smaller: this fraction of the
  /// feature's internal scale (the standard deviation of its observed values) [1], in
  /// [kMinResolutionFraction, kMaxResolutionFraction] (why: see there).
  double resolution_fraction = 1e-3;
  /// A state whose responsibilities sum to less than this keeps its previous mean and
  /// covariance instead of being re-estimated from ~nothing [observations].
  double min_state_mass = 1e-8;
  /// Complete rows are read straight from the data. false routes them through the missing-
  /// pattern code instead (marginals and conditional expectations with nothing missing); the
  /// results agree to rounding (tests check it).
  bool use_complete_fast_path = true;

  /// "" when usable, otherwise what is wrong.
  std::string validate() const;
};

/// A Gaussian mixture in feature units: state j ~ N(means[j], covariances[j]) with weight c_j.
struct Mixture {
  Eigen::VectorXd weights;                   ///< c_j [1], size N, sums to 1
  std::vector<Eigen::VectorXd> means;        ///< mu_j [feature units], each size M
  std::vector<Eigen::MatrixXd> covariances;  ///< R_j [feature units^2], each M x M, SPD

  int numStates() const { return static_cast<int>(means.size()); }
  int dimension() const { return means.empty() ? 0 : static_cast<int>(means.front().size()); }
  /// "" when sizes agree, everything is finite, weights are >= 0 and sum to 1 (1e-9) and
  /// covariances are symmetric positive definite.
  std::string validate() const;
};

/// What one EM run did.
struct EmReport {
  int iterations = 0;             ///< E+M iterations performed
  bool converged = false;         ///< delta < delta_threshold * t was reached
  bool hit_iteration_cap = false; ///< stopped by max_iterations before stabilising
  double delta = 0.0;             ///< delta of eq. (12) at the last iteration (0 before L iterations)
  double log_likelihood = 0.0;    ///< L(S) of eq. (4) for the returned mixture [nats, feature units]
  std::size_t observations = 0;          ///< rows used (at least one observed feature)
  std::size_t incomplete_observations = 0;  ///< rows used with >= 1 missing feature
  std::size_t missing_values = 0;        ///< missing entries in the used rows
  std::size_t dropped_observations = 0;  ///< rows with nothing observed (responsibility = c_j)
  std::size_t non_finite_values = 0;     ///< +-Inf entries treated as missing
  std::size_t out_of_range_values = 0;   ///< finite entries outside the usable range (inUsableRange), treated as missing
  std::size_t covariance_floors = 0;     ///< (state, iteration) pairs where R was floored
  std::size_t empty_state_updates = 0;   ///< (state, iteration) pairs kept for lack of mass
  std::size_t unexplained_observations = 0; ///< (row, iteration) pairs with every state at log 0: w = c_j
  std::size_t invalid_initial_fixes = 0; ///< weights/means/covariances repaired (initial or non-SPD)
};

/// Observations prepared once for any number of EM runs: standardised, with complete rows
/// separated from incomplete ones and the latter grouped by missing pattern.
class EmData {
 public:
  /// observations: t x M, row = observation, NaN = missing. lower/upper: the features' sensor
  /// bounds [feature units], size M or empty (or unusable, see usableFeatureBounds: then
  /// ignored); their half width is the scale of a feature whose observed values are constant
  /// or absent (else 1 feature unit), and values far outside them are not used (inUsableRange).
  explicit EmData(const Eigen::MatrixXd& observations, const Eigen::VectorXd& lower = Eigen::VectorXd(),
                  const Eigen::VectorXd& upper = Eigen::VectorXd());

  Eigen::Index rows() const { return rows_; }                ///< t, including dropped rows
  int dimension() const { return static_cast<int>(center_.size()); }  ///< M
  std::size_t usedRows() const { return complete_rows_.size() + incomplete_rows_.size(); }
  const Eigen::VectorXd& center() const { return center_; }  ///< [feature units]
  const Eigen::VectorXd& scale() const { return scale_; }    ///< [feature units], > 0
  std::size_t droppedRows() const { return dropped_rows_.size(); }
  std::size_t nonFiniteValues() const { return non_finite_values_; }
  std::size_t outOfRangeValues() const { return out_of_range_values_; }  ///< finite, not used (inUsableRange)
  std::size_t missingValues() const { return missing_values_; }
  std::size_t incompleteRows() const { return incomplete_rows_.size(); }

 private:
  friend class ExpectationMaximization;
  Eigen::Index rows_ = 0;
  Eigen::VectorXd center_, scale_;
  /// Complete rows, standardised, column-major (a feature is contiguous): the fast path, which
  /// the kernels read in place. Feature k of complete row r is complete_[k complete_stride_ + r];
  /// every column starts on a 64-byte boundary (em_kernels::kAlignment), whatever the build's
  /// own Eigen alignment.
  em_kernels::AlignedVector<double> complete_;
  Eigen::Index complete_stride_ = 0;
  std::vector<Eigen::Index> complete_rows_;  ///< original row of each complete_ row
  /// Incomplete rows, standardised (NaN kept), grouped: rows of pattern p are
  /// incomplete_[pattern_begin_[p] .. pattern_begin_[p+1]).
  Eigen::MatrixXd incomplete_;
  std::vector<Eigen::Index> incomplete_rows_;
  std::vector<std::vector<int>> pattern_observed_;  ///< observed feature indices of pattern p
  std::vector<std::size_t> pattern_begin_;
  std::vector<Eigen::Index> dropped_rows_;
  std::size_t non_finite_values_ = 0;
  std::size_t out_of_range_values_ = 0;
  std::size_t missing_values_ = 0;
  /// sum over used rows of sum over observed features of log scale_k: L(S) in feature units
  /// is L(S) in standardised units minus this.
  double log_scale_total_ = 0.0;
};

/// Result of one EM run.
struct EmResult {
  Mixture mixture;                   ///< feature units
  /// t x N, w_ij of eq. (7) for the returned mixture, rows in the order of the input
  /// (a dropped row gets the weights c_j). Each row sums to 1.
  Eigen::MatrixXd responsibilities;
  EmReport report;
};

/// EM with a fixed number of states. Stateless apart from its parameters; const methods are
/// safe to call concurrently.
class ExpectationMaximization {
 public:
  explicit ExpectationMaximization(EmParams params = EmParams());
  const EmParams& params() const { return params_; }

  /// The paper's initialisation: c_j = 1/N, mu_j uniform inside [lower, upper] (the sensors'
  /// physical limits), R_j = I in the internal standardised units of data, i.e.
  /// diag(data.scale()^2) in feature units.
  static Mixture paperInitialisation(int num_states, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                     const EmData& data, std::uint64_t seed);

  /// Iterates E-step (7) and M-step (8)-(10) from `initial` until delta (11)-(12) <
  /// delta_threshold * t or max_iterations, then a final E-step for the returned mixture.
  /// An invalid initial mixture (non-SPD, bad weights) is repaired and counted, never fatal;
  /// a dimension mismatch or zero states returns `initial` unchanged with an empty report.
  EmResult fit(const EmData& data, const Mixture& initial) const;

  /// E-step only: t x N responsibilities of `mixture` for data (rows in input order) and
  /// optionally L(S) (4) [nats].
  Eigen::MatrixXd responsibilities(const EmData& data, const Mixture& mixture, double* log_likelihood = nullptr) const;

  /// Responsibilities of one observation (NaN = missing; nothing observed gives c_j), size N.
  static Eigen::VectorXd responsibilities(const Mixture& mixture, const Eigen::VectorXd& observation);

 private:
  EmParams params_;
};

/// Entropy of state j as printed in eq. (13): H_j = sum_i w_ij log w_ij (0 log 0 = 0) [nats], <= 0.
Eigen::VectorXd paperEntropy(const Eigen::MatrixXd& responsibilities);
/// Entropy of each state's normalised responsibilities q_ij = w_ij / sum_i w_ij:
/// H_j = -sum_i q_ij log q_ij [nats], in [0, log t]; exp(H_j) is the effective number of
/// observations state j represents. A state with no mass gets 0.
Eigen::VectorXd normalizedEntropy(const Eigen::MatrixXd& responsibilities);

/// Free parameters of an N-state mixture in M dimensions whose covariances are of `type`: N - 1
/// weights, N M means, and covariances: full N M(M+1)/2, diagonal N M, tied M(M+1)/2,
/// tied-diagonal M. Full: N (1 + M + M(M+1)/2) - 1.
double mixtureParameterCount(int num_states, int dimension, CovarianceType type = CovarianceType::Full);

}  // namespace core
}  // namespace topo_em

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
// plain EM.
//
// Numerics: EM runs on internally standardised data (per feature: minus the mean, divided by
// the standard deviation of the observed values; a constant or absent feature falls back to
// half the width of its sensor bounds), so features in m^2 and m^4 are equally well
// conditioned; parameters go in and come out in feature units. The E-step is done in the log
// domain (log-sum-exp), so responsibilities are never 0/0. After each M-step a covariance R is
// floored so that R >= D^2 (Loewner order) with D = diag(resolution), the smallest spread a
// state may have along each feature, in feature units: when R - D^2 is not positive definite,
// the eigenvalues of D^-1 R D^-1 below 1 are raised to 1. A state whose responsibilities sum to
// (almost) nothing keeps its previous mean and covariance. Every such intervention is counted
// in EmReport. A term exp(log w_ij - max_j log w_ij) below e^-70 is set to 0: it cannot change
// any sum, and it keeps the arithmetic out of the (slow) subnormal range.
//
// Speed: rows are processed in blocks of 256 by vectorised kernels (log-densities, log-sum-exp,
// delta, sufficient statistics as raw moments), complete rows straight from a column-major
// copy, incomplete ones per missing pattern with the pattern's marginal states. The kernels
// are built for SSE2, AVX2 and AVX-512 and the CPU's best is chosen at load time, so results
// are bit-for-bit deterministic for one CPU and build, and agree to rounding (~1e-15) across
// CPUs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace topo_em {
namespace core {

/// Parameters of the fixed-N EM (defaults are the ones the mapper uses).
struct EmParams {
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
  /// or empty. Typically the sensor resolution carried through the feature extraction.
  Eigen::VectorXd feature_resolution;
  /// Resolution used where feature_resolution is empty or smaller: this fraction of the
  /// feature's internal scale (the standard deviation of its observed values) [1].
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
  /// bounds [feature units], size M or empty; their half width is the scale of a feature whose
  /// observed values are constant or absent (else 1 feature unit).
  explicit EmData(const Eigen::MatrixXd& observations, const Eigen::VectorXd& lower = Eigen::VectorXd(),
                  const Eigen::VectorXd& upper = Eigen::VectorXd());

  Eigen::Index rows() const { return rows_; }                ///< t, including dropped rows
  int dimension() const { return static_cast<int>(center_.size()); }  ///< M
  std::size_t usedRows() const { return complete_rows_.size() + incomplete_rows_.size(); }
  const Eigen::VectorXd& center() const { return center_; }  ///< [feature units]
  const Eigen::VectorXd& scale() const { return scale_; }    ///< [feature units], > 0
  std::size_t droppedRows() const { return dropped_rows_.size(); }
  std::size_t nonFiniteValues() const { return non_finite_values_; }
  std::size_t missingValues() const { return missing_values_; }
  std::size_t incompleteRows() const { return incomplete_rows_.size(); }

 private:
  friend class ExpectationMaximization;
  Eigen::Index rows_ = 0;
  Eigen::VectorXd center_, scale_;
  /// Complete rows, standardised, column-major (a feature is contiguous): the fast path.
  Eigen::MatrixXd complete_;
  std::vector<Eigen::Index> complete_rows_;  ///< original row of each complete_ row
  /// Incomplete rows, standardised (NaN kept), grouped: rows of pattern p are
  /// incomplete_[pattern_begin_[p] .. pattern_begin_[p+1]).
  Eigen::MatrixXd incomplete_;
  std::vector<Eigen::Index> incomplete_rows_;
  std::vector<std::vector<int>> pattern_observed_;  ///< observed feature indices of pattern p
  std::vector<std::size_t> pattern_begin_;
  std::vector<Eigen::Index> dropped_rows_;
  std::size_t non_finite_values_ = 0;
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

/// Free parameters of an N-state full-covariance mixture in M dimensions:
/// N (1 + M + M(M+1)/2) - 1.
double mixtureParameterCount(int num_states, int dimension);

}  // namespace core
}  // namespace topo_em

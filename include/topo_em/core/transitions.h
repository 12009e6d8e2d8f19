// Transition probabilities between map states: the "bindings" of the paper's Figure 1, which it
// leaves to its ref. [3] (an HMM over the topological map). Estimated here from the mapper's
// responsibilities w_ij (eq. 7) of consecutive observations. Eigen + STL only.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace topo_em {
namespace core {

struct TransitionParams {
  /// Dirichlet pseudo-count alpha added to every soft count xi_ij [observations]. Keeps every
  /// row stochastic (a state never left gets a uniform row) and every transition non-zero, but
  /// small enough that a transition never seen stays ~0 next to one seen even once.
  double dirichlet_alpha = 0.01;

  /// "" when usable, otherwise what is wrong (alpha must be finite and > 0).
  std::string validate() const;
};

/// What TransitionEstimator::estimate() computed, with what it had to leave out.
struct TransitionEstimate {
  /// N x N soft transition counts xi_ij = sum_t w_{t-1,i} w_{t,j} over the pairs used, without
  /// the prior [observations]. counts.sum() == pairs_used (each row of w sums to 1).
  Eigen::MatrixXd counts;
  /// N x N, row-stochastic: (counts(i, j) + alpha) / (sum_k counts(i, k) + N alpha).
  /// Assign to TopoMap::transitions (same state order as the responsibility columns).
  Eigen::MatrixXd transitions;
  std::size_t pairs_used = 0;     ///< consecutive (t-1, t) pairs that contributed
  std::size_t pairs_at_breaks = 0;  ///< pairs skipped because a segment break lies between them
  std::size_t rows_rejected = 0;  ///< rows with a non-finite or negative entry, or summing to 0
  std::size_t breaks_ignored = 0;  ///< break indices <= 0 or >= t (no pair to cut), or repeated
};

/// Soft transition counting (the expected transition counts of the Baum-Welch M-step with the
/// forward-backward pair posteriors replaced by the product of the mixture responsibilities of
/// consecutive observations, which is what the mapper has):
///
///   xi_ij = sum over t in [1, T) with no break at t of  w_{t-1,i} * w_{t,j}
///   A_ij  = (xi_ij + alpha) / (sum_k xi_ik + N * alpha)
///
/// w is T x N in time order (row t = responsibilities of observation t, one column per state).
/// Each row is divided by its sum before use, so rows need not be exactly normalised; a row with
/// a NaN/Inf or negative entry, or all zeros, is rejected and neither pair touching it counts.
/// A segment break b means rows b-1 and b are not contiguous in time (a time gap, a rosbag loop,
/// a new session): the pair (b-1, b) is skipped. Breaks may be unsorted or repeated.
class TransitionEstimator {
 public:
  using Params = TransitionParams;

  /// Throws std::invalid_argument with validate()'s message when params are invalid.
  explicit TransitionEstimator(const TransitionParams& params = TransitionParams());

  const TransitionParams& params() const { return params_; }

  /// T x N responsibilities -> N x N transitions. With N = 0 the matrices are 0 x 0; with fewer
  /// than two usable rows every row of `transitions` is uniform (only the prior).
  TransitionEstimate estimate(const Eigen::MatrixXd& responsibilities,
                              const std::vector<std::size_t>& segment_breaks = {}) const;

 private:
  TransitionParams params_;
};

}  // namespace core
}  // namespace topo_em

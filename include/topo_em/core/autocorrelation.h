// Integrated autocorrelation time of a time-ordered (multivariate) series, and the standardised
// residuals of stored observations under a mixture, from which DynamicEm estimates how many
// independent observations its store holds (issue 15: the state-count rule for correlated
// observations). Eigen + STL only.
//
// tau = 1 + 2 sum_{k>=1} rho(k) [observations] is the factor by which correlation inflates the
// variance of a mean over the series: n correlated observations carry the information of
// n / tau independent ones (Sokal 1997, "Monte Carlo methods in statistical mechanics",
// section 3; Madras & Sokal 1988).
//
// Estimator: Sokal's automatic window. tau(K) = 1 + 2 sum_{k=1}^{K} rho(k), with K the smallest
// lag such that K >= c tau(K) (c = AutocorrelationParams::window_factor, default 5). Why this
// one: it is the standard estimator for one long series (emcee's, Goodman & Weare's), has no
// tuning beyond c (5 keeps the truncation bias of an exponential decay below e^-5 = 0.7 % of
// tau while the variance, ~ 2 (2K + 1) / n tau^2, stays small), and it needs the
// autocorrelation only up to K ~ 5 tau, so a direct sum costs O(n c tau) per dimension with no
// FFT: for the mapper's store (n <= 20,000, tau of residuals ~ 1-50) that is <= ~5 M
// multiply-adds, cheaper than one EM iteration. (Geyer's initial positive sequence needs no c
// but is noisier for short series of a few thousand; batch means need a batch length, which
// is what we are estimating.) rho(k) = C(k) / C(0) with C(k) = sum over the pairs (i, i + k)
// where both are observed of (z_i - zbar)(z_{i+k} - zbar), divided by the number of those
// pairs: a missing value (NaN) leaves a gap, it is not filled.
//
// Several dimensions: tau of each column, then their mean weighted by each column's number of
// observed values. Why the mean: a likelihood-ratio statistic of Gaussian states is a sum over
// (whitened) dimensions of terms each inflated by its own tau_k, so the factor for the sum is
// the weighted mean of the tau_k (the max would let one slow feature set the rate for all).
//
// Degenerate input: fewer than AutocorrelationParams::min_length observed values in a column,
// a constant column (C(0) = 0, e.g. a feature that never changes) or a column with no finite
// value has no measurable correlation and counts as tau = 1 with weight 0 (it does not pull
// the mean); if no column is usable the result is 1. Non-finite values (+-Inf) are missing.
// The result is clamped to [1, n / min_effective_observations] (n the rows of the series), so
// n / tau >= min_effective_observations and log(n / tau) stays a usable penalty; it is never
// NaN.
#pragma once

#include <cstddef>
#include <string>

#include <Eigen/Core>

#include "topo_em/core/em.h"

namespace topo_em {
namespace core {

struct AutocorrelationParams {
  /// c of Sokal's window K >= c tau [1], >= 1.
  double window_factor = 5.0;
  /// Columns with fewer observed values count as tau = 1 (weight 0) [observations], >= 2.
  std::size_t min_length = 20;
  /// The largest lag summed is rows / this [1], >= 2: beyond a quarter of the series the
  /// autocorrelation estimate is mostly noise.
  double max_lag_fraction_divisor = 4.0;
  /// tau <= rows / this, so at least this many effective observations remain [observations], >= 1.
  double min_effective_observations = 10.0;

  std::string validate() const;
};

/// What the estimate found, per series.
struct AutocorrelationEstimate {
  double tau = 1.0;            ///< integrated autocorrelation time, clamped [observations], >= 1
  double tau_unclamped = 1.0;  ///< before the clamp to [1, rows / min_effective_observations] [observations]
  int window = 0;              ///< Sokal's K, the largest over the usable columns [observations]
  bool window_reached = true;  ///< false: some column hit the largest lag before K >= c tau (tau is then a lower bound)
  int usable_columns = 0;      ///< columns that entered the mean
};

/// tau of one series (NaN = missing).
AutocorrelationEstimate integratedAutocorrelationTime(const Eigen::VectorXd& series,
                                                      const AutocorrelationParams& params = AutocorrelationParams());
/// tau of a multivariate series: rows in time order, one column per dimension (NaN = missing),
/// aggregated as the header says.
AutocorrelationEstimate integratedAutocorrelationTime(const Eigen::MatrixXd& series,
                                                      const AutocorrelationParams& params = AutocorrelationParams());

/// Standardised residuals of observations x (t x M, rows in time order, NaN = missing) under
/// mixture, each row against its MAP state j (the largest of resp's row, t x N): z_i =
/// L_j^-1 (o_i - mu_j) over the observed features of o_i, L_j the Cholesky factor of R_j
/// restricted to them; component k of z_i is written in column k of its observed feature
/// (the residual of that feature given the observed features before it, whitened), missing
/// features stay NaN. With a state's correct mean and covariance every column has mean 0 and
/// variance 1 within the state, so the columns' autocorrelation is the correlation in time of
/// what the map does not explain. A row with nothing observed is all NaN. Sizes that do not
/// agree give an empty matrix.
Eigen::MatrixXd standardisedResiduals(const Eigen::MatrixXd& x, const Mixture& mixture, const Eigen::MatrixXd& resp);

}  // namespace core
}  // namespace topo_em

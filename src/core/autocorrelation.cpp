#include "topo_em/core/autocorrelation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "topo_em/core/gaussian.h"
#include "topo_em/core/marginal_whitener.h"

namespace topo_em {
namespace core {

namespace {

struct ColumnTau {
  bool usable = false;
  double tau = 1.0;
  int window = 0;
  bool window_reached = true;
  double observed = 0.0;
};

// Sokal's automatic window on one column (see the header); non-finite values are gaps.
ColumnTau columnTau(const Eigen::Ref<const Eigen::VectorXd>& z, const AutocorrelationParams& params) {
  ColumnTau out;
  const Eigen::Index n = z.size();
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n), mask = Eigen::VectorXd::Zero(n);
  double sum = 0.0, largest = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!std::isfinite(z[i])) continue;
    mask[i] = 1.0;
    sum += z[i];
    largest = std::max(largest, std::abs(z[i]));
  }
  out.observed = mask.sum();
  if (out.observed < static_cast<double>(params.min_length)) return out;
  const double mean = sum / out.observed;
  for (Eigen::Index i = 0; i < n; ++i)
    if (mask[i] > 0.0) d[i] = z[i] - mean;
  const double c0 = d.squaredNorm() / out.observed;
  // Constant (up to the rounding of the mean): nothing to correlate.
  const double resolution = 1e-12 * largest;
  if (!(c0 > resolution * resolution) || !std::isfinite(c0)) return out;
  out.usable = true;
  const Eigen::Index max_lag =
      std::max<Eigen::Index>(1, static_cast<Eigen::Index>(static_cast<double>(n) / params.max_lag_fraction_divisor));
  double tau = 1.0;
  out.window_reached = false;
  Eigen::Index k = 1;
  for (; k <= max_lag; ++k) {
    const Eigen::Index len = n - k;
    const double pairs = mask.head(len).dot(mask.tail(len));
    if (pairs > 0.0) tau += 2.0 * (d.head(len).dot(d.tail(len)) / pairs) / c0;
    if (static_cast<double>(k) >= params.window_factor * tau) {
      out.window_reached = true;
      break;
    }
  }
  out.window = static_cast<int>(std::min(k, max_lag));
  out.tau = std::isfinite(tau) ? std::max(1.0, tau) : 1.0;
  return out;
}

AutocorrelationEstimate aggregate(const Eigen::MatrixXd& series, const AutocorrelationParams& params) {
  AutocorrelationEstimate est;
  if (!params.validate().empty()) return est;
  double weighted = 0.0, weight = 0.0;
  for (Eigen::Index k = 0; k < series.cols(); ++k) {
    const ColumnTau c = columnTau(series.col(k), params);
    if (!c.usable) continue;
    ++est.usable_columns;
    weighted += c.observed * c.tau;
    weight += c.observed;
    est.window = std::max(est.window, c.window);
    est.window_reached = est.window_reached && c.window_reached;
  }
  est.tau_unclamped = weight > 0.0 ? weighted / weight : 1.0;
  const double hi = std::max(1.0, static_cast<double>(series.rows()) / params.min_effective_observations);
  est.tau = std::isfinite(est.tau_unclamped) ? std::clamp(est.tau_unclamped, 1.0, hi) : 1.0;
  return est;
}

}  // namespace

std::string AutocorrelationParams::validate() const {
  std::ostringstream err;
  if (!(window_factor >= 1.0) || !std::isfinite(window_factor)) err << "window_factor must be >= 1; ";
  if (min_length < 2) err << "min_length must be >= 2; ";
  if (!(max_lag_fraction_divisor >= 2.0) || !std::isfinite(max_lag_fraction_divisor))
    err << "max_lag_fraction_divisor must be >= 2; ";
  if (!(min_effective_observations >= 1.0) || !std::isfinite(min_effective_observations))
    err << "min_effective_observations must be >= 1; ";
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

AutocorrelationEstimate integratedAutocorrelationTime(const Eigen::VectorXd& series, const AutocorrelationParams& params) {
  return aggregate(Eigen::MatrixXd(series), params);
}

AutocorrelationEstimate integratedAutocorrelationTime(const Eigen::MatrixXd& series, const AutocorrelationParams& params) {
  return aggregate(series, params);
}

Eigen::MatrixXd standardisedResiduals(const Eigen::MatrixXd& x, const Mixture& mixture, const Eigen::MatrixXd& resp) {
  const int n = mixture.numStates();
  const Eigen::Index m = x.cols();
  if (n == 0 || resp.rows() != x.rows() || resp.cols() != n || mixture.dimension() != m) return Eigen::MatrixXd();
  Eigen::MatrixXd z = Eigen::MatrixXd::Constant(x.rows(), m, std::numeric_limits<double>::quiet_NaN());
  MarginalWhitener whitener(mixture);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    if (!whitener.setRow(x.row(i))) continue;
    Eigen::Index j = 0;
    resp.row(i).maxCoeff(&j);
    const Eigen::VectorXd* d = whitener.whiten(static_cast<int>(j));
    if (!d) continue;  // not SPD: no residual (left missing)
    const std::vector<int>& o = whitener.observed();
    for (std::size_t b = 0; b < o.size(); ++b) z(i, o[b]) = (*d)[static_cast<Eigen::Index>(b)];
  }
  return z;
}

}  // namespace core
}  // namespace topo_em

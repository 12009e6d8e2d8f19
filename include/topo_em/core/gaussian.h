// Gaussian densities over observations with missing features (the paper's "empty set").
// Eigen + STL only.
#pragma once

#include <Eigen/Core>
#include <Eigen/Cholesky>

namespace topo_em {
namespace core {

/// A missing feature value is stored as quiet NaN in an observation vector.
inline bool isMissing(double v) { return v != v; }

/// Number of observed (non-NaN) entries of o.
int countObserved(const Eigen::VectorXd& o);

/// log(sum(exp(x))) computed without overflow; -inf for an empty or all -inf vector.
double logSumExp(const Eigen::Ref<const Eigen::VectorXd>& x);

/// out[i] = exp(in[i]) for in[i] in [-708, 0], the range of log-domain responsibilities
/// (log w - max log w). Relative error <= 4e-16 (as std::exp); inputs must be clamped to >= -708
/// by the caller (exp(-708) = 3.3e-308 is the smallest value produced). Division- and
/// branch-free, so the compiler vectorises it: ~1.5x Eigen's exp with SSE2, ~2x with AVX-512.
void expNonPositive(const double* in, double* out, Eigen::Index n);

/// A multivariate normal N(mu, R) (paper eq. 1) with its Cholesky factor cached.
///
/// logPdf() marginalises the missing dimensions of an observation: the marginal of a Gaussian
/// over the observed subset o_obs is N(mu_obs, R_obs,obs), so the missing entries are simply
/// dropped (Ghahramani & Jordan 1994). An observation with nothing observed has density 1
/// (log 0): it carries no information.
class Gaussian {
 public:
  Gaussian() = default;
  /// cov must be symmetric positive definite; ok() says whether its Cholesky succeeded.
  Gaussian(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov);

  bool ok() const { return ok_; }
  int dimension() const { return static_cast<int>(mean_.size()); }
  const Eigen::VectorXd& mean() const { return mean_; }
  const Eigen::MatrixXd& covariance() const { return cov_; }
  /// log |R|
  double logDeterminant() const { return log_det_; }

  /// log N(o; mu, R) over the observed entries of o [log of feature-units^-k].
  double logPdf(const Eigen::VectorXd& o) const;
  /// The same for a complete observation (no NaN check): the fast path.
  double logPdfComplete(const Eigen::Ref<const Eigen::VectorXd>& o) const;
  /// Squared Mahalanobis distance of a complete observation.
  double mahalanobis2(const Eigen::Ref<const Eigen::VectorXd>& o) const;

 private:
  Eigen::VectorXd mean_;
  Eigen::MatrixXd cov_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  double log_det_ = 0.0;
  bool ok_ = false;
};

}  // namespace core
}  // namespace topo_em

// Gaussian densities over observations with missing features (the paper's "empty set").
// Eigen + STL only.
#pragma once

#include <cstdint>
#include <cstring>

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

/// expNonPositive() of one value, inline so that a loop elsewhere (the E-step kernel) can
/// vectorise it together with the rest of its body. Same formula, same results. Always inlined:
/// GCC does not inline an ordinary function into a caller compiled for another instruction set
/// (the E-step's AVX-512 clone in a -march=native build), and one call per exp is ~3x slower.
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline double expNonPositiveOne(double x) {
  // exp(x) = 2^k exp(r), k = round(x / ln 2), r = x - k ln 2 in [-ln2/2, ln2/2] (Cody-Waite
  // split of ln 2), exp(r) by its degree-12 Taylor polynomial (truncation < 2e-16 there), 2^k
  // built in the exponent bits. Rounding uses the 1.5 * 2^52 trick, whose low mantissa bits
  // then hold k, so no float-to-int conversion (absent from SSE2) is needed.
  constexpr double kLog2e = 1.4426950408889634074;
  constexpr double kLn2Hi = 6.93147180369123816490e-01, kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kMagic = 6755399441055744.0;
  constexpr std::int64_t kMagicBits = 0x4338000000000000;  // the bits of kMagic
  const double t = x * kLog2e + kMagic;
  const double k = t - kMagic;
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;
  double p = 1.0 / 479001600.0;
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  std::int64_t t_bits;
  std::memcpy(&t_bits, &t, sizeof(double));
  const std::int64_t scale_bits = (t_bits - kMagicBits + 1023) << 52;
  double scale;
  std::memcpy(&scale, &scale_bits, sizeof(double));
  return p * scale;
}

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

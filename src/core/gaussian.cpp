#include "topo_em/core/gaussian.h"

#include <cmath>
#include <limits>
#include <vector>

namespace topo_em {
namespace core {

namespace {
constexpr double kLog2Pi = 1.8378770664093454836;  // log(2 pi)
}

int countObserved(const Eigen::VectorXd& o) {
  int n = 0;
  for (Eigen::Index k = 0; k < o.size(); ++k) n += isMissing(o[k]) ? 0 : 1;
  return n;
}

double logSumExp(const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (x.size() == 0) return -std::numeric_limits<double>::infinity();
  const double m = x.maxCoeff();
  if (!std::isfinite(m)) return m;
  return m + std::log((x.array() - m).exp().sum());
}

// Also compiled for AVX2 and AVX-512, the CPU's best version picked at load time (as em.cpp).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")))
#endif
void expNonPositive(const double* in, double* out, Eigen::Index n) {
  for (Eigen::Index i = 0; i < n; ++i) out[i] = expNonPositiveOne(in[i]);
}

Gaussian::Gaussian(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov)
    : mean_(mean), cov_(cov), llt_(cov) {
  ok_ = cov.rows() == mean.size() && cov.cols() == mean.size() && llt_.info() == Eigen::Success;
  if (ok_) {
    const Eigen::VectorXd d = llt_.matrixL().toDenseMatrix().diagonal();
    log_det_ = 2.0 * d.array().log().sum();
    ok_ = std::isfinite(log_det_);
  }
}

double Gaussian::mahalanobis2(const Eigen::Ref<const Eigen::VectorXd>& o) const {
  const Eigen::VectorXd z = llt_.matrixL().solve(o - mean_);
  return z.squaredNorm();
}

double Gaussian::logPdfComplete(const Eigen::Ref<const Eigen::VectorXd>& o) const {
  return -0.5 * (static_cast<double>(mean_.size()) * kLog2Pi + log_det_ + mahalanobis2(o));
}

double Gaussian::logPdf(const Eigen::VectorXd& o) const {
  const int m = static_cast<int>(mean_.size());
  std::vector<int> observed;
  observed.reserve(m);
  for (int k = 0; k < m; ++k)
    if (!isMissing(o[k])) observed.push_back(k);
  const int k_obs = static_cast<int>(observed.size());
  if (k_obs == m) return logPdfComplete(o);
  if (k_obs == 0) return 0.0;
  Eigen::VectorXd diff(k_obs);
  Eigen::MatrixXd sub(k_obs, k_obs);
  for (int a = 0; a < k_obs; ++a) {
    diff[a] = o[observed[a]] - mean_[observed[a]];
    for (int b = 0; b < k_obs; ++b) sub(a, b) = cov_(observed[a], observed[b]);
  }
  // A principal submatrix of an SPD matrix is SPD, so this factorisation succeeds when ok().
  const Eigen::LLT<Eigen::MatrixXd> llt(sub);
  const Eigen::VectorXd z = llt.matrixL().solve(diff);
  const double log_det = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  return -0.5 * (static_cast<double>(k_obs) * kLog2Pi + log_det + z.squaredNorm());
}

}  // namespace core
}  // namespace topo_em

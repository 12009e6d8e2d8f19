#include "topo_em/core/marginal_whitener.h"

#include <cmath>

namespace topo_em {
namespace core {

bool MarginalWhitener::setRow(const Eigen::Ref<const Eigen::RowVectorXd, 0, Eigen::InnerStride<>>& row) {
  observed_.clear();
  values_.clear();
  for (Eigen::Index k = 0; k < row.size(); ++k) {
    if (!std::isfinite(row[k])) continue;
    observed_.push_back(static_cast<int>(k));
    values_.push_back(row[k]);
  }
  if (observed_.empty()) return false;
  if (set_ == nullptr || *set_key_ != observed_) {
    auto it = sets_.find(observed_);
    if (it == sets_.end()) {
      Set s;
      s.factor.resize(static_cast<std::size_t>(mixture_.numStates()));
      s.d.resize(static_cast<Eigen::Index>(observed_.size()));
      it = sets_.emplace(observed_, std::move(s)).first;
    }
    set_ = &it->second;
    set_key_ = &it->first;
  }
  return true;
}

const Eigen::VectorXd* MarginalWhitener::whiten(int j) {
  const std::size_t js = static_cast<std::size_t>(j);
  std::unique_ptr<Eigen::LLT<Eigen::MatrixXd>>& f = set_->factor[js];
  if (!f) f = std::make_unique<Eigen::LLT<Eigen::MatrixXd>>(mixture_.covariances[js](observed_, observed_));
  if (f->info() != Eigen::Success) return nullptr;
  const Eigen::VectorXd& mu = mixture_.means[js];
  for (std::size_t a = 0; a < observed_.size(); ++a)
    set_->d[static_cast<Eigen::Index>(a)] = values_[a] - mu[observed_[a]];
  f->matrixL().solveInPlace(set_->d);
  return &set_->d;
}

}  // namespace core
}  // namespace topo_em

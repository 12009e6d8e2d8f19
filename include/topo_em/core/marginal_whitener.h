// Whitened offsets of observations with missing features from a mixture's states.
#pragma once

#include <map>
#include <memory>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "topo_em/core/em.h"

namespace topo_em {
namespace core {

/// L_o^-1 (x_o - mu_o) for an observation x and a state of a mixture: o the features x has
/// (finite entries), L_o the Cholesky factor of the state's covariance over o. That is the
/// marginal of eq. 1 over the observed features (Ghahramani & Jordan 1994), whitened: its squared
/// norm is the Mahalanobis distance, chi-square with |o| degrees of freedom under the state.
///
/// The factor of each (observed set, state) is made when first asked for and kept, and the offset
/// is solved in place in a scratch vector of that set: after a set's first row, a row costs no
/// heap allocation (a vector per row and state for the set, the offset and the solve's copy had
/// been most of a re-fit's novelty test). Rows of a store mostly share the set of the row before,
/// which is tried first. Users: the re-fits' novelty tails (dynamic_em.cpp) and residuals for
/// tau (autocorrelation.h standardisedResiduals).
///
/// Keeps a reference to the mixture, which must outlive it and stay unchanged.
class MarginalWhitener {
 public:
  explicit MarginalWhitener(const Mixture& mixture) : mixture_(mixture) {}

  /// Makes `row` (size M, the mixture's dimension) the current observation; false when none of
  /// its entries is finite (then no whiten()). Row of any stride: a row of a column-major store.
  bool setRow(const Eigen::Ref<const Eigen::RowVectorXd, 0, Eigen::InnerStride<>>& row);
  /// The current row's observed features, ascending.
  const std::vector<int>& observed() const { return observed_; }
  /// L_o^-1 (x_o - mu_o) of state j for the current row, in the set's scratch vector (valid until
  /// the next whiten() or setRow()); null when state j's covariance over o is not positive
  /// definite.
  const Eigen::VectorXd* whiten(int j);

 private:
  struct Set {
    std::vector<std::unique_ptr<Eigen::LLT<Eigen::MatrixXd>>> factor;  // per state, made on first use
    Eigen::VectorXd d;                                                 // scratch, size |o|
  };
  const Mixture& mixture_;
  std::map<std::vector<int>, Set> sets_;
  std::vector<int> observed_;
  std::vector<double> values_;  // the current row's observed values, in observed_ order
  Set* set_ = nullptr;          // the current row's
  const std::vector<int>* set_key_ = nullptr;
};

}  // namespace core
}  // namespace topo_em

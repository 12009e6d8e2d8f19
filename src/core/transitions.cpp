#include "topo_em/core/transitions.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace topo_em {
namespace core {

std::string TransitionParams::validate() const {
  std::ostringstream err;
  if (!(std::isfinite(dirichlet_alpha) && dirichlet_alpha > 0.0))
    err << "dirichlet_alpha must be finite and > 0 (is " << dirichlet_alpha << ")";
  return err.str();
}

TransitionEstimator::TransitionEstimator(const TransitionParams& params) : params_(params) {
  const std::string err = params_.validate();
  if (!err.empty()) throw std::invalid_argument("TransitionParams: " + err);
}

TransitionEstimate TransitionEstimator::estimate(const Eigen::MatrixXd& responsibilities,
                                                 const std::vector<std::size_t>& segment_breaks) const {
  const Eigen::Index t_rows = responsibilities.rows();
  const Eigen::Index n = responsibilities.cols();
  TransitionEstimate out;
  out.counts = Eigen::MatrixXd::Zero(n, n);

  // starts_segment[t]: row t is not contiguous with row t-1.
  std::vector<bool> starts_segment(static_cast<std::size_t>(t_rows), false);
  for (std::size_t b : segment_breaks) {
    if (b == 0 || b >= static_cast<std::size_t>(t_rows) || starts_segment[b]) {
      ++out.breaks_ignored;
      continue;
    }
    starts_segment[b] = true;
  }

  // Normalised copy of the previous usable row; `have_prev` false after a rejected row or a break.
  Eigen::VectorXd prev(n), cur(n);
  bool have_prev = false;
  for (Eigen::Index t = 0; t < t_rows; ++t) {
    const auto row = responsibilities.row(t);
    const double sum = row.sum();
    const bool usable = n > 0 && row.allFinite() && (row.array() >= 0.0).all() && sum > 0.0 && std::isfinite(sum);
    if (!usable) {
      ++out.rows_rejected;
      have_prev = false;
      continue;
    }
    cur = row.transpose() / sum;
    if (have_prev) {
      if (starts_segment[static_cast<std::size_t>(t)]) {
        ++out.pairs_at_breaks;
      } else {
        out.counts.noalias() += prev * cur.transpose();  // xi_ij += w_{t-1,i} w_{t,j}
        ++out.pairs_used;
      }
    }
    prev.swap(cur);
    have_prev = true;
  }

  out.transitions = out.counts.array() + params_.dirichlet_alpha;
  for (Eigen::Index i = 0; i < n; ++i) out.transitions.row(i) /= out.transitions.row(i).sum();
  return out;
}

}  // namespace core
}  // namespace topo_em

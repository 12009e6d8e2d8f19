#include "topo_em/core/state_matching.h"

#include <algorithm>

namespace topo_em {
namespace core {

Eigen::MatrixXd coAssignment(const Eigen::MatrixXd& old_resp, const Eigen::MatrixXd& new_resp) {
  if (old_resp.rows() != new_resp.rows() || old_resp.rows() == 0)
    return Eigen::MatrixXd::Zero(old_resp.cols(), new_resp.cols());
  return old_resp.transpose() * new_resp;
}

StateMatch matchStates(const Eigen::MatrixXd& old_resp, const std::vector<std::uint32_t>& old_ids,
                       const Eigen::MatrixXd& new_resp, double min_fraction, std::uint32_t* next_id) {
  const int n_old = static_cast<int>(old_ids.size());
  const int n_new = static_cast<int>(new_resp.cols());
  StateMatch out;
  out.ids.assign(static_cast<std::size_t>(n_new), 0);
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n_old, n_new);
  if (old_resp.cols() == n_old && old_resp.rows() == new_resp.rows()) c = coAssignment(old_resp, new_resp);
  // A row with a NaN (bad input upstream) must not decide anything.
  if (!c.allFinite()) c.setZero();
  const Eigen::VectorXd mass = c.rowwise().sum();  // n_a

  // Each old state has at most one majority taker; a new state taken by several keeps the id of
  // the largest mass.
  std::vector<int> heir(static_cast<std::size_t>(n_new), -1);
  std::vector<bool> old_kept(static_cast<std::size_t>(n_old), false);
  for (int a = 0; a < n_old; ++a) {
    if (!(mass[a] >= kMinMatchObservations)) continue;
    Eigen::Index b = 0;
    const double best = c.row(a).maxCoeff(&b);
    if (!(best > 0.5 * mass[a])) continue;
    const int prev = heir[static_cast<std::size_t>(b)];
    if (prev < 0 || best > c(prev, b)) heir[static_cast<std::size_t>(b)] = a;
  }
  std::vector<bool> added(static_cast<std::size_t>(n_new), false);
  for (int b = 0; b < n_new; ++b) {
    const int a = heir[static_cast<std::size_t>(b)];
    if (a >= 0) {
      out.ids[static_cast<std::size_t>(b)] = old_ids[static_cast<std::size_t>(a)];
      old_kept[static_cast<std::size_t>(a)] = true;
    } else {
      out.ids[static_cast<std::size_t>(b)] = (*next_id)++;
      added[static_cast<std::size_t>(b)] = true;
      out.added_ids.push_back(out.ids[static_cast<std::size_t>(b)]);
    }
  }
  for (int a = 0; a < n_old; ++a)
    if (!old_kept[static_cast<std::size_t>(a)]) out.removed_ids.push_back(old_ids[static_cast<std::size_t>(a)]);
  std::sort(out.added_ids.begin(), out.added_ids.end());
  std::sort(out.removed_ids.begin(), out.removed_ids.end());

  for (int a = 0; a < n_old; ++a) {
    if (!(mass[a] >= kMinMatchObservations)) continue;
    const bool removed = !old_kept[static_cast<std::size_t>(a)];
    Eigen::Index largest = 0;
    c.row(a).maxCoeff(&largest);
    for (int b = 0; b < n_new; ++b) {
      if (!removed && !added[static_cast<std::size_t>(b)]) continue;
      const double fraction = c(a, b) / mass[a];
      if (!(fraction > 0.0)) continue;
      if (fraction >= min_fraction || (removed && b == largest))
        out.lineage.push_back({old_ids[static_cast<std::size_t>(a)], out.ids[static_cast<std::size_t>(b)],
                               std::min(1.0, fraction)});
    }
  }
  std::sort(out.lineage.begin(), out.lineage.end(), [](const LineageEntry& x, const LineageEntry& y) {
    return x.old_id != y.old_id ? x.old_id < y.old_id : x.new_id < y.new_id;
  });
  return out;
}

}  // namespace core
}  // namespace topo_em

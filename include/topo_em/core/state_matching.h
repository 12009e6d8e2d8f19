// Which state of a re-fitted map is which state of the map before it, from the stored
// observations' responsibilities: ids that follow places, and the lineage of splits and merges.
// Eigen + STL only.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/topo_map.h"

namespace topo_em {
namespace core {

/// What matchStates() decided.
struct StateMatch {
  std::vector<std::uint32_t> ids;      ///< id of each new state, in new_resp's column order
  std::vector<std::uint32_t> added_ids, removed_ids;  ///< new in / gone from the map, ascending
  std::vector<LineageEntry> lineage;   ///< see TopoMap::lineage; by old_id, then new_id
};

/// The soft co-assignment of the observations both fits used: C(a, b) = sum_i w_old(i, a)
/// w_new(i, b), the number of observations old state a explained that new state b explains
/// now [observations]. old_resp is T x N_old, new_resp T x N_new, rows the same T observations.
Eigen::MatrixXd coAssignment(const Eigen::MatrixXd& old_resp, const Eigen::MatrixXd& new_resp);

/// Ids for the states of a re-fit. The rule: new state b keeps old state a's id when b explains
/// the majority of a's observations, C(a, b) > n_a / 2 with n_a = sum_b C(a, b) >= 1 observation.
/// Why a majority of the old state's observations:
///   - it follows the place whatever EM did to its Gaussian: a state whose mean moved or whose
///     covariance grew as data came (a young map, a place seen from new angles) still explains
///     the same observations, where a distance between the Gaussians before and after (the
///     Bhattacharyya match this replaces) loses it;
///   - it is one-to-one on the old side by construction (no two new states can each hold more
///     than half of a's observations), and on the new side a state holding the majority of
///     several old ones (a merge) keeps the id of the one it took the most observations from, so
///     greedy by mass is the optimal assignment here, not an approximation of it;
///   - only the observations the old map was fitted to count: observations stored since, of a
///     place the old map had no state for, are explained by some old state only for want of a
///     better one, and would let a new room state take the corridor's id;
///   - a split of a in two halves of about equal size gives both halves new ids (neither is
///     the old place more than the other) and the lineage says a -> both; a 70/30 split keeps
///     a's id on the 70 % part and lists a -> the 30 % part.
/// Unmatched new states get fresh ids from *next_id (incremented; ids are never reused).
/// lineage lists (old, new) pairs with the old id removed or the new id added and
/// C(a, b) >= min_fraction * n_a; a removed state with n_a >= 1 always lists its largest share.
/// A removed state that explained less than one of those observations (its observations left
/// the store) has no lineage: the place disappeared. With N_old = 0 every state is new.
StateMatch matchStates(const Eigen::MatrixXd& old_resp, const std::vector<std::uint32_t>& old_ids,
                       const Eigen::MatrixXd& new_resp, double min_fraction, std::uint32_t* next_id);

/// Smallest n_a [observations] for a state to hand its id or lineage on.
constexpr double kMinMatchObservations = 1.0;

}  // namespace core
}  // namespace topo_em

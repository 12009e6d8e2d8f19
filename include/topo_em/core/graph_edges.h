// The edges of the topological map's graph (the paper's Figure 1 bindings), from the soft
// transition counts: one rule, used by the rviz TopoMap display and by the offline tool's
// plot (through the map file it writes). Eigen + STL only.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace topo_em {
namespace core {

struct GraphEdgeParams {
  /// An edge i -> j carries at least this share of the soft count of leaving i,
  /// xi_ij / sum_{k != i} xi_ik [1], in (0, 1].
  double min_share = 0.2;
  /// ... and at least this soft count [transitions], >= 0. One pass from i to j adds ~1 to xi_ij
  /// (responsibilities handing over from i to j over a few observations sum to about one
  /// transition); 0.5 keeps a single pass and drops the trickle that overlapping Gaussians
  /// leave between states the robot never moved between.
  double min_count = 0.5;

  std::string validate() const;
};

/// One edge i -> j, i != j (indices into the map's states).
struct GraphEdge {
  int from = 0;
  int to = 0;
  double count = 0.0;  ///< xi_ij [transitions]
  double share = 0.0;  ///< xi_ij / sum_{k != i} xi_ik [1]
};

/// The rule: i -> j is an edge when xi_ij >= min_share of i's departures and >= min_count.
/// Why departures and not probabilities: with stays of 0.98-1.00 every off-diagonal probability
/// is tiny (a corridor left once has P(corridor -> entrance) ~ 1 / 1000), so a fixed probability
/// threshold draws nothing or everything; where the robot goes when it does leave a state is
/// the structure, and the soft counts say it with the Dirichlet prior left out. A state never
/// left (only self counts) has no edges out. `counts` is N x N (TopoMap::transition_counts);
/// anything else, or a non-finite or negative entry, gives no edges. Ordered by from, then to.
std::vector<GraphEdge> graphEdges(const Eigen::MatrixXd& counts, const GraphEdgeParams& params = GraphEdgeParams());

}  // namespace core
}  // namespace topo_em

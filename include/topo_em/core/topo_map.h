// The topological map: states s_j ~ N(mu_j, R_j) with weights c_j (paper eq. 1) and the
// transition probabilities between them (the bindings of the paper's Figure 1).
// Eigen + STL only; this is what the mapper produces, the localizer consumes, and map files hold.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace topo_em {
namespace core {

/// One state s_j of the map.
struct MapState {
  std::uint32_t id = 0;           ///< stable id, never reused after the state is removed
  double weight = 0.0;            ///< c_j [1]
  Eigen::VectorXd mean;           ///< mu_j [feature units], size M
  Eigen::MatrixXd covariance;     ///< R_j [feature units^2], M x M, symmetric positive definite
  double observation_count = 0;   ///< sum_i w_ij over the store [observations]
  double entropy = 0.0;           ///< H_j per TopoMap::entropy_mode [nats]
};

/// How the map was estimated (copied into the TopoMap message).
struct FitReport {
  std::size_t observations_used = 0;  ///< t
  int em_iterations = 0;              ///< iterations of the last stabilisation
  double log_likelihood = 0.0;        ///< L(S), eq. (4) [nats]
  double delta = 0.0;                 ///< delta, eq. (12)
  bool converged = false;             ///< delta < Delta_delta before the iteration cap
  /// Integrated autocorrelation time tau of the residuals the state count was chosen with
  /// (dynamic_em.h, SampleSize) [observations], >= 1; 1 = observations counted independent.
  double autocorrelation_time = 1.0;
  /// t / tau, the independent observations the store is worth [observations].
  double effective_observations = 0.0;
};

/// One line of a re-fit's lineage: where the stored observations of a state of the previous map
/// went (state_matching.h). A state that kept its id is not listed against itself.
struct LineageEntry {
  std::uint32_t old_id = 0;  ///< a state of the map before the re-fit
  std::uint32_t new_id = 0;  ///< a state of this map
  /// Share of old_id's stored observations that new_id explains now: sum_i w_old(i) w_new(i) over
  /// the observations both fits used, divided by sum_i w_old(i) [1], in (0, 1].
  double fraction = 0.0;
};

struct TopoMap {
  std::vector<std::string> feature_names;  ///< M names, the order of every mean/covariance
  std::vector<std::string> feature_units;  ///< M units
  std::vector<MapState> states;            ///< N states
  /// N x N, row-stochastic: transitions(i, j) = P(s_t = states[j] | s_{t-1} = states[i]).
  /// Empty (0 x 0) means "not estimated": consumers use a sticky default.
  Eigen::MatrixXd transitions;
  /// N x N soft transition counts xi_ij the transitions were estimated from, without the
  /// Dirichlet prior (transitions.h) [observations]; graph_edges.h draws the graph from them.
  /// Empty (0 x 0) when unknown (a map file of format version 1).
  Eigen::MatrixXd transition_counts;
  /// How the states of the map before the last re-fit became these: an entry for every (old,
  /// new) pair where old_id was removed or new_id was added by that re-fit and new_id explains
  /// at least DynamicEmParams::lineage_min_fraction of old_id's observations (a removed state
  /// always lists its largest share). Empty when the re-fit kept every id, for a first fit and
  /// for a loaded map (it describes one re-fit, so map files do not hold it).
  std::vector<LineageEntry> lineage;
  FitReport report;
  std::string entropy_mode = "normalized";  ///< "paper" or "normalized" (see dynamic_em.h)
  /// Structure of the states' covariances (em.h CovarianceType): "full" (each state its own),
  /// "diagonal" (each its own, off-diagonal entries 0), "tied" (every state the same matrix) or
  /// "tied_diagonal". The covariances are stored in full for every type (a consumer needs no
  /// other code); validate() checks that they have the structure named.
  std::string covariance_type = "full";
  double stamp = 0.0;                        ///< time of the newest observation used [s]

  int numStates() const { return static_cast<int>(states.size()); }
  int numFeatures() const { return static_cast<int>(feature_names.size()); }
  /// Index of the state with this id, or -1.
  int indexOf(std::uint32_t id) const;
  /// Empty string when consistent (sizes agree, weights sum to 1, covariances SPD and of the
  /// structure covariance_type names, transitions row-stochastic, ids unique, everything
  /// finite); otherwise what is wrong.
  std::string validate() const;
};

}  // namespace core
}  // namespace topo_em

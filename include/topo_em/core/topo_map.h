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
};

struct TopoMap {
  std::vector<std::string> feature_names;  ///< M names, the order of every mean/covariance
  std::vector<std::string> feature_units;  ///< M units
  std::vector<MapState> states;            ///< N states
  /// N x N, row-stochastic: transitions(i, j) = P(s_t = states[j] | s_{t-1} = states[i]).
  /// Empty (0 x 0) means "not estimated": consumers use a sticky default.
  Eigen::MatrixXd transitions;
  FitReport report;
  std::string entropy_mode = "normalized";  ///< "paper" or "normalized" (see dynamic_em.h)
  double stamp = 0.0;                        ///< time of the newest observation used [s]

  int numStates() const { return static_cast<int>(states.size()); }
  int numFeatures() const { return static_cast<int>(feature_names.size()); }
  /// Index of the state with this id, or -1.
  int indexOf(std::uint32_t id) const;
  /// Empty string when consistent (sizes agree, weights sum to 1, covariances SPD, transitions
  /// row-stochastic, ids unique, everything finite); otherwise what is wrong.
  std::string validate() const;
};

}  // namespace core
}  // namespace topo_em

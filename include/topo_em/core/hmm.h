// Localisation in the topological map as a hidden Markov model (the paper's ref. [3]; Rabiner's
// ref. [9]): hidden state = the place s_j the robot is in, emission b_j(o) = N(o; mu_j, R_j)
// (eq. 1, missing features marginalised), transitions = TopoMap::transitions (the bindings).
// Online forward filter, offline Viterbi and forward-backward smoother. Eigen + STL only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/gaussian.h"
#include "topo_em/core/topo_map.h"

namespace topo_em {
namespace core {

struct HmmParams {
  /// P(s_t = i | s_{t-1} = i) used when the map has no transitions (0 x 0); the remaining
  /// 1 - p is spread uniformly over the other states [1]. In [0, 1].
  double default_self_transition = 0.9;
  /// Mixed into every transition row, A' = (1 - eps) A + eps / N, and into the initial belief,
  /// pi' = (1 - eps) pi + eps / N, so the filter can always leave a state it wrongly believes in
  /// and Viterbi always has a path (a state of weight 0 stays reachable) [1]. In [0, 1).
  double transition_floor = 1e-4;
  /// Belief mass a state gets when it appears in setMap() (new id); the carried-over states
  /// share the rest [1]. In [0, 1).
  double new_state_prior = 0.01;
  /// Emission floor relative to the best state: log b_j(o) is raised to at least
  /// max_k log b_k(o) - max_log_emission_ratio before the belief update, so one outlier
  /// observation changes a belief ratio by at most this factor [nats]. +inf disables it.
  /// (The reported log predictive likelihood always uses the raw emissions.) > 0.
  double max_log_emission_ratio = 50.0;
  /// Initial belief (first map, reset(), and the fallback when nothing carries over):
  /// true = the state weights c_j (eq. 10), false = uniform.
  bool initial_belief_from_weights = true;

  /// "" when usable, otherwise what is wrong.
  std::string validate() const;
};

/// The HMM a TopoMap defines under HmmParams; what HmmFilter, viterbi() and smooth() all use.
struct HmmModel {
  std::vector<std::uint32_t> ids;  ///< state ids, in map order
  std::vector<Gaussian> emissions;  ///< b_j = N(mu_j, R_j)
  Eigen::MatrixXd transitions;      ///< N x N effective A' (default and floor applied), row-stochastic
  Eigen::VectorXd initial;          ///< N, pi' (weights or uniform, floor applied), sums to 1
  int num_features = 0;             ///< M

  int numStates() const { return static_cast<int>(ids.size()); }

  /// Builds the model. Returns "" or what is wrong (map.validate(), invalid params); `model` is
  /// untouched on error. A map with zero states is an error.
  static std::string build(const TopoMap& map, const HmmParams& params, HmmModel* model);

  /// Raw log b_j(o) per state into *log_b (size N), NaN mapped to -inf. o must have size M;
  /// +-Inf entries must already be replaced by NaN (see sanitizeObservation).
  void logEmissions(const Eigen::VectorXd& o, Eigen::VectorXd* log_b) const;
};

/// Replaces +-Inf entries of o by NaN (missing) and returns how many there were: an infinite
/// feature value carries no usable information and would turn the Gaussian into NaN.
int sanitizeObservation(Eigen::VectorXd* o);

/// What one forward step did.
enum class HmmUpdateStatus {
  kUpdated,         ///< prediction and correction
  kPredictionOnly,  ///< no feature observed (all NaN/Inf): prediction step only
  kAllUnlikely,     ///< every emission underflowed to 0 (or the prediction gave all observed
                    ///< states zero mass): prediction kept as the belief
  kNoMap,           ///< setMap() has not succeeded yet: nothing done
  kWrongSize,       ///< o.size() != number of map features: nothing done, belief unchanged
};

const char* toString(HmmUpdateStatus status);

struct HmmUpdate {
  HmmUpdateStatus status = HmmUpdateStatus::kNoMap;
  Eigen::VectorXd belief;        ///< N, P(s_t = j | o_1..o_t), sums to 1, map order (empty for kNoMap)
  int best_index = -1;           ///< argmax of belief (lowest index on ties), -1 for kNoMap
  std::uint32_t best_id = 0;     ///< states[best_index].id
  double best_probability = 0.0; ///< belief[best_index] [1]
  /// log p(o_t | o_1..o_{t-1}) = log sum_j P(s_t = j | o_1..t-1) b_j(o_t) [nats, of feature
  /// units^-k]; 0 for kPredictionOnly / kWrongSize / kNoMap (no information); for kAllUnlikely
  /// the most negative finite double (never -inf).
  double log_predictive = 0.0;
  int observed_features = 0;     ///< k, features that were neither NaN nor Inf
  int infinite_features = 0;     ///< +-Inf entries, treated as missing
};

/// Scaled forward filter (Rabiner eq. 19-20, with emissions in the log domain and the max
/// subtracted before exponentiation):
///   predict: p_t = A'^T alpha_{t-1};  correct: alpha_t(j) ∝ p_t(j) exp(log b_j(o_t) - max_k log b_k(o_t)).
/// Right after the initial belief is set (first map, reset(), or a setMap() with nothing to
/// carry over) it is P(s_1) itself, so that step has no prediction (alpha_1 = pi b(o_1), eq. 19):
/// over a whole sequence logLikelihood() then equals smooth()'s log p(o_1..o_T) when
/// max_log_emission_ratio is +inf.
class HmmFilter {
 public:
  using Params = HmmParams;

  /// Throws std::invalid_argument with validate()'s message when params are invalid.
  explicit HmmFilter(const HmmParams& params = HmmParams());

  const HmmParams& params() const { return params_; }

  /// Installs a (new version of the) map. Returns "" or what is wrong; on error the previous map
  /// and belief are kept. The belief carries over by state id: surviving ids keep their mass,
  /// renormalised to 1 - n_new * new_state_prior; each new id gets new_state_prior (when n_new
  /// * new_state_prior >= 1, the new states share 1/2). If no mass survives (every believed
  /// state was removed, or this is the first map) the belief becomes the initial belief.
  std::string setMap(const TopoMap& map);
  bool hasMap() const { return model_.numStates() > 0; }
  const HmmModel& model() const { return model_; }

  /// One forward step with observation o (size M, NaN = missing).
  HmmUpdate update(const Eigen::VectorXd& o);

  /// Back to the initial belief over the current map (keeps the map).
  void reset();

  /// Current belief (N, sums to 1; empty before the first successful setMap()).
  const Eigen::VectorXd& belief() const { return belief_; }
  /// Steps that ran (kUpdated, kPredictionOnly, kAllUnlikely) since construction / reset().
  std::size_t steps() const { return steps_; }
  /// Steps that ended kAllUnlikely since construction / reset().
  std::size_t unlikelySteps() const { return unlikely_steps_; }
  /// Sum of log_predictive over the kUpdated steps since construction / reset() [nats].
  double logLikelihood() const { return log_likelihood_; }

 private:
  void setInitialBelief();
  HmmUpdate makeResult(HmmUpdateStatus status) const;

  HmmParams params_;
  HmmModel model_;
  Eigen::VectorXd belief_;
  Eigen::VectorXd log_b_;  // scratch, avoids an allocation per update
  bool at_start_ = true;   // belief_ is the initial belief P(s_1): the next update does not predict
  std::size_t steps_ = 0;
  std::size_t unlikely_steps_ = 0;
  double log_likelihood_ = 0.0;
};

struct ViterbiResult {
  std::string error;              ///< "" on success (then path has one entry per row)
  std::vector<int> path;          ///< most likely state index per observation row (map order)
  /// max over paths of log [pi(s_1) b_{s_1}(o_1) prod_t A'(s_{t-1}, s_t) b_{s_t}(o_t)] [nats]
  double log_probability = 0.0;
  std::size_t unlikely_rows = 0;  ///< rows where every emission underflowed: treated as missing
  std::size_t infinite_features = 0;  ///< +-Inf entries, treated as missing
};

/// Most likely state sequence (Rabiner eq. 30-35, in the log domain). observations is T x M,
/// NaN = missing; ties go to the lowest state index. Uses pi, A' and the raw emissions (no
/// max_log_emission_ratio: that is a guard of the online filter, not part of the model). Errors: invalid map/params, wrong number
/// of columns, or no path of non-zero probability (only possible with transition_floor = 0).
ViterbiResult viterbi(const TopoMap& map, const Eigen::MatrixXd& observations,
                      const HmmParams& params = HmmParams());

struct SmootherResult {
  std::string error;               ///< "" on success
  Eigen::MatrixXd posteriors;      ///< T x N, gamma_t(j) = P(s_t = j | o_1..o_T), rows sum to 1
  double log_likelihood = 0.0;     ///< log p(o_1..o_T) (rows that underflowed excluded) [nats]
  std::size_t unlikely_rows = 0;   ///< as in ViterbiResult
  std::size_t infinite_features = 0;
};

/// Scaled forward-backward (Rabiner eq. 27 with scaling, sec. V-A). Same model and row
/// handling as viterbi().
SmootherResult smooth(const TopoMap& map, const Eigen::MatrixXd& observations,
                      const HmmParams& params = HmmParams());

}  // namespace core
}  // namespace topo_em

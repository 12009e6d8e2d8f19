// Dynamic EM (paper sections 3.2-3.3, Figures 2-3): EM with a number of states that adapts to
// the data, run online on a bounded store of observations. Eigen + STL only.
//
// One refit():
//   1. stabilise EM (em.h) with the current states, warm-started from the previous solution
//      (the paper's initialisation with initial_states states the first time; a warm start of
//      more than max_states states is cut down first); a warm refit goes on to 2-4 only when
//      the search schedule says so (DynamicEmParams::search_period), else it ends here at 5;
//   2. if a state's entropy (13) is <= H_min, remove the one with the lowest entropy and go to 1;
//   3. otherwise try to remove the state whose loss costs least likelihood (only kept if the
//      model-size-penalised score improves: catches spurious splits the entropy cannot see),
//      then try to add one state initialised per section 3.3 and re-stabilise; "check whether
//      it improved the representation" is: the penalised score improves and no state of the
//      new model has entropy <= H_min. A rejected trial restores the previous model;
//   4. stop when, over the last oscillation_interval trials, the number of states stayed
//      within oscillation_threshold of its current value without an accepted change
//      ("the number of states oscillates around a given value"), or after max_outer_steps;
//   5. give ids (state_matching.h): a state of the new map keeps the id of the previous state
//      whose stored observations it took the majority of, any other state gets a fresh id; ids
//      are never reused; the map's lineage says where the observations of removed states went
//      and where added states came from.
//
// The penalised score is BIC = -2 L(S) + penalty_factor * p log t with p the free parameter
// count (em.h mixtureParameterCount). Its penalty grows with log t while the likelihood gain
// of splitting one Gaussian place does not grow with t, so the number of states does not grow
// with the amount of data. penalty_factor > 1 is the paper's "low accuracy" knob.
//
// Correlated observations (issue 15, DynamicEmParams::sample_size): BIC assumes t independent
// observations. The mapper's are windowed statistics of a slowly moving robot, so consecutive
// ones share most of their samples and t overstates the evidence for a split by the
// integrated autocorrelation time tau of what the map does not explain (autocorrelation.h).
// With SampleSize::Effective (the default) models are compared on t_eff = t / tau effective
// observations: score = -2 L(S) / tau + penalty_factor * p log(t / tau). Both terms change:
// dividing only log t by tau would lower the penalty and split more. tau is estimated at the
// start of each search from the standardised residuals of the warm-stabilised current states
// (autocorrelation.h standardisedResiduals, each observation against its MAP state) and kept
// fixed while that search compares models, so that every comparison within it uses one scale
// (each model's own tau would compare likelihoods in different units, and a model that
// explains more would also get a smaller tau, a second reward for the same split). The
// residuals, not the raw features: tau of the raw features also counts the time the robot
// spends in one place (issue 15 measured that it collapses every map to one state). Because
// the current states can lack a place (the first fit from N_0 states, a place entered since, two
// places merged by an earlier fit), whose unexplained observations inflate tau and would then
// refuse the very split that explains them, a search about to stop re-estimates tau from the
// richest model it fitted (its result, or a refused addition trial with no state at or below
// H_min) when that has more states than the model tau came from, and, when the new tau is
// smaller by more than kTauRefineRatio (dynamic_em.cpp), searches on from its current model
// with that tau (at most kTauRefineRounds times). This is how quasi-likelihood model selection
// treats its dispersion factor: QAIC and the F test of nested GLMs take it from the most
// general model considered. SampleSize::Independent is tau = 1, plain BIC, the rule of the
// paper preset (launch/config/mapper.yaml with penalty_factor 20).
//
// Why this reading of section 3.2 (README text):
//   (13) as printed, H_j = sum_i w_ij log w_ij, is <= 0 and is ~0 both for a state that
//   explains no observation and for one that explains thousands with certainty, so a threshold
//   on it cannot say "this state represents too few observations". The default criterion is
//   the entropy of the state's normalised responsibilities q_ij = w_ij / sum_i w_ij: exp(H_j)
//   is the effective number of observations the state represents (exactly n for n hard
//   members), so H_min = log 20 reads "remove a state that represents fewer than ~20
//   observations", independent of t. Entropy alone cannot refuse a spurious split of one big
//   place: both halves represent many observations. "Check whether the new state improved the
//   representation" is therefore a likelihood test penalised for model size, BIC (MDL's
//   two-part code length, up to a factor 2): accept N+1 states only if
//   -2 L(S_N+1) + p_N+1 log t < -2 L(S_N) + p_N log t. Splitting one Gaussian place gains a
//   likelihood that stays O(1) as t grows while the penalty grows with log t, so a 3-place data
//   set gives 3 states at 1,000 and at 100,000 observations; a real new place gains O(t) and is
//   always accepted. The same test guards a removal trial (the state whose removal costs the
//   least likelihood), which undoes spurious states left by a too large N_0 or by EM's local
//   optima. The paper-literal (13) is kept as EntropyMode::Paper.
//
// Entropy modes (see normalizedEntropy / paperEntropy in em.h):
//   Normalized (default): H_j = -sum_i q_ij log q_ij, q_ij = w_ij / sum_i w_ij; exp(H_j) is the
//     effective number of observations the state represents, so H_min = log(n_min) removes a
//     state that represents fewer than n_min observations, whatever t is.
//   Paper: H_j = sum_i w_ij log w_ij exactly as (13) is printed. It is <= 0, near 0 both for a
//     state that explains nothing and one that explains many observations with certainty, and
//     it scales with t; it measures how ambiguous a state's memberships are, not how many
//     observations it represents. H_min must then be <= 0 (in nats, summed over the store).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/em.h"
#include "topo_em/core/topo_map.h"

namespace topo_em {
namespace core {

enum class EntropyMode { Normalized, Paper };
/// How many observations the add/remove check counts (see "Correlated observations" above).
enum class SampleSize {
  Effective,    ///< t / tau, tau estimated from the residuals at each search (default)
  Independent,  ///< t: every stored observation independent, plain BIC (the paper preset)
};
/// Section 3.3's initialisations of a new state's mean.
enum class NewStateInit {
  Combination,        ///< random convex combination of 2..N-1 current means (2 when N = 2; N = 1 falls back)
  Uniform,            ///< uniform inside the sensor bounds
  PoorlyRepresented,  ///< an observation drawn with probability ~ 1 - P(o|S) (see dynamic_em.cpp)
};

std::string toString(EntropyMode mode);  ///< "normalized" / "paper" (TopoMap::entropy_mode)
std::string toString(NewStateInit init);  ///< "combination" / "uniform" / "poorly_represented"
std::string toString(SampleSize size);    ///< "effective" / "independent"

struct DynamicEmParams {
  /// Physical limits of each feature [feature units], size M (this sets M), lower < upper,
  /// usable as em.h says (|bound| <= kMaxFeatureMagnitude, upper - lower >= kMinFeatureSpan).
  Eigen::VectorXd feature_lower;
  Eigen::VectorXd feature_upper;
  /// EM of each stabilisation: max_iterations, L, Delta_delta, resolution floor (em.h).
  EmParams em;
  int initial_states = 1;       ///< N_0, states of the first fit [states], >= 1
  int max_states = 32;          ///< hard cap on N [states]
  EntropyMode entropy_mode = EntropyMode::Normalized;
  /// H_min [nats]. Normalized: log of the smallest effective number of observations a state
  /// must represent (default log 20). Paper: a threshold on sum_i w_ij log w_ij, <= 0.
  double entropy_threshold = 2.995732273553991;
  NewStateInit new_state_init = NewStateInit::PoorlyRepresented;
  double penalty_factor = 1.0;  ///< multiplies BIC's p log t (p log(t / tau) with Effective) [1], > 0
  /// Effective: compare models on t / tau observations, tau the residuals' autocorrelation
  /// time estimated at each search; Independent: on t (plain BIC). Why Effective is the
  /// default: it is right for any observation rate, window and speed, where Independent needs
  /// penalty_factor re-tuned to each (issue 15; the rate-invariance test in test_dynamic_em).
  SampleSize sample_size = SampleSize::Effective;
  int oscillation_interval = 4; ///< trials over which N must stay put before stopping [trials]
  int oscillation_threshold = 1;///< allowed |N_trial - N| in that interval [states]
  int max_outer_steps = 40;     ///< cap on stabilisations per refit (reported when hit)
  /// Warm re-fits run steps 2-4 (the add/remove search) only when it may change the map: at
  /// least every search_period re-fits, and at once when a state's entropy is <= H_min or when
  /// novelty_observations observations stored since the last search lie outside every state's
  /// 99.9 % region (a place the map lacks). Otherwise the warm stabilisation (step 1) is the
  /// re-fit. 1 = search at every re-fit, the paper's procedure [re-fits], >= 1.
  int search_period = 10;
  /// ... and when the observations stored since the last search are at least this fraction of
  /// the store (a young map, still changing: every re-fit while the store is under
  /// 50 / search_fraction observations at a re-fit per 50) [1], in (0, 1].
  double search_fraction = 0.1;
  /// See search_period [observations], >= 1. Default 20 = exp(H_min) of the default entropy
  /// threshold: fewer new observations cannot make a state the entropy rule would keep.
  int novelty_observations = 20;
  /// TopoMap::lineage lists an (old, new) pair of a re-fit that removed the old id or added the
  /// new one when the new state explains at least this share of the old state's stored
  /// observations (state_matching.h) [1], in (0, 1].
  double lineage_min_fraction = 0.1;
  std::size_t store_capacity = 20000;  ///< observations kept; the oldest is evicted first
  /// Fewer used observations than this and refit() does not fit (reported) [observations].
  std::size_t min_observations = 10;
  std::uint64_t seed = 1;       ///< all randomness (initialisations) comes from this

  std::string validate() const;
};

/// What one refit() did.
struct FitResult {
  bool fitted = false;          ///< false: not enough observations or invalid params (see message)
  std::string message;          ///< why not fitted, or ""
  FitReport report;             ///< of the final stabilisation (topo_map.h)
  EmReport last_em;             ///< full report of the final stabilisation
  int num_states = 0;
  /// Score of the final model the search compared: -2 L / tau + penalty_factor p log(t / tau)
  /// (tau = 1 with SampleSize::Independent: BIC) [nats].
  double bic = 0.0;
  /// tau the comparisons used: estimated at this refit's search, else the last search's (1
  /// before any and with SampleSize::Independent) [observations]; also in report.
  double autocorrelation_time = 1.0;
  /// t / autocorrelation_time [observations]; also in report.
  double effective_observations = 0.0;
  /// Estimates of tau this refit made (0 without a search; 2+ when the search was refined).
  int autocorrelation_estimates = 0;
  int outer_steps = 0;          ///< stabilisations run
  bool searched = false;        ///< steps 2-4 ran (see DynamicEmParams::search_period)
  /// Observations stored since the last search outside every state's 99.9 % region, counted
  /// under the states the last search settled on, before deciding (0 when the search ran anyway).
  int novel_observations = 0;
  bool stopped_by_oscillation = false;
  bool hit_outer_cap = false;   ///< max_outer_steps reached first
  int accepted_additions = 0, rejected_additions = 0;
  int accepted_removals = 0, rejected_removals = 0;  ///< BIC-checked removal trials
  int entropy_removals = 0;     ///< states removed because H_j <= H_min
  /// States removed before the first stabilisation because the warm start had more than
  /// max_states (lowered by setParams, or a loaded map of more states): the cheapest one by
  /// one, as the removal trial chooses, without a BIC check (the cap is hard).
  int max_states_removals = 0;
  /// New-state inits that fell back: Combination with N < 2 -> PoorlyRepresented;
  /// PoorlyRepresented with every observation fully represented -> Uniform.
  int init_fallbacks = 0;
  std::vector<std::uint32_t> added_ids, removed_ids;  ///< ids new in / gone from the map
  std::vector<int> state_count_history;  ///< N of each stabilised model, in order
  std::size_t covariance_floors = 0;     ///< summed over all EM runs of this refit
  std::size_t empty_state_updates = 0;   ///< summed over all EM runs of this refit
};

/// Online dynamic EM over a bounded observation store. Not thread-safe: the caller serialises
/// access (addObservation/refit/map must not run concurrently on one object).
class DynamicEm {
 public:
  /// Check params.validate() first; an invalid object never fits (refit reports why).
  explicit DynamicEm(DynamicEmParams params);

  const DynamicEmParams& params() const { return params_; }
  int dimension() const { return static_cast<int>(params_.feature_lower.size()); }

  /// Names and units of the M features (copied into map()); ignored unless both have size M.
  bool setFeatureNames(const std::vector<std::string>& names, const std::vector<std::string>& units);

  /// Append an observation (size M, NaN = missing, +-Inf counted and treated as missing) taken
  /// at `stamp` [s]. O(M). A finite value outside the bounds is kept and counted
  /// (outOfBoundsValues), one outside the range EM uses (em.h inUsableRange: more than
  /// kOutOfRangeSpans spans outside) is counted and treated as missing (outOfRangeValues). A row
  /// with nothing observed, of the wrong size or with a non-finite stamp is dropped and
  /// counted. When the store is full the oldest observation is evicted.
  void addObservation(const Eigen::VectorXd& observation, double stamp);

  /// Re-estimate the map from the store, warm-started from the current states.
  FitResult refit();
  /// The next refit() runs the add/remove search whatever search_period says (the final map
  /// of a finished recording: the offline tool).
  void requestSearch() { search_due_ = true; }

  /// Replaces the current states by a map's (a saved map loaded by the mapper): its ids are
  /// kept and new ids continue after the largest, its states are the warm start of the next
  /// refit(). "" or why it was refused (dimension differs from M, map.validate() fails); on
  /// refusal nothing changes. The store is kept. A map whose entropy_mode is not params()'s
  /// gets its entropies recomputed as setParams does (kept as loaded when the store is empty);
  /// one of more than max_states states is cut down at the next refit().
  std::string setMap(const TopoMap& map);

  /// Changes the parameters at run time (thresholds tuned while watching the map), keeping the
  /// store and the states. Refused, with the reason, when params.validate() fails or when M,
  /// the feature bounds, the store capacity or the seed would change. A new entropy_mode
  /// applies at once: the states' entropies are recomputed in it from the responsibilities of
  /// the last refit (those of observation_count); after setMap, from the store's (kept as
  /// loaded when the store is empty). A lower max_states applies at the next refit().
  std::string setParams(const DynamicEmParams& params);

  /// The current map: states with stable ids, weights, means, covariances (and their
  /// covariance_type: EmParams::covariance_type once refit, the loaded map's after setMap), observation_count
  /// (sum_i w_ij over the store), entropy (per entropy_mode), report; transitions left empty.
  TopoMap map() const;

  /// t x N responsibilities of the store (rows in time order, columns in map() state order)
  /// for the current states; a row with nothing usable gets c_j. Empty before the first fit.
  Eigen::MatrixXd storeResponsibilities() const;
  /// Stamps of the store rows, oldest first [s].
  Eigen::VectorXd storeStamps() const;
  /// Responsibilities of one observation for the current states (size N; empty before a fit),
  /// its values taken as addObservation would store them.
  Eigen::VectorXd responsibilities(const Eigen::VectorXd& observation) const;

  const Mixture& mixture() const { return mixture_; }
  const std::vector<std::uint32_t>& stateIds() const { return ids_; }
  std::size_t storeSize() const { return store_size_; }

  std::size_t observationsReceived() const { return received_; }
  std::size_t observationsDropped() const { return dropped_; }  ///< nothing observed / wrong size
  std::size_t observationsEvicted() const { return evicted_; }
  std::size_t nonFiniteValues() const { return non_finite_; }   ///< +-Inf entries made missing
  std::size_t outOfBoundsValues() const { return out_of_bounds_; }  ///< kept, but counted
  std::size_t outOfRangeValues() const { return out_of_range_; }    ///< made missing (see addObservation)
  std::size_t covarianceFloors() const { return covariance_floors_; }  ///< over all refits

 private:
  Eigen::MatrixXd storeMatrix() const;
  /// observation (size M) with every value EM would not use made NaN, each counted in its
  /// counter; finite values kept outside the bounds are counted in out_of_bounds.
  Eigen::VectorXd usableValues(const Eigen::VectorXd& observation, std::size_t* non_finite, std::size_t* out_of_range,
                               std::size_t* out_of_bounds) const;
  /// entropy_ of the current states in params_.entropy_mode (see setParams).
  void refreshEntropy();

  DynamicEmParams params_;
  std::string params_error_;
  std::vector<std::string> names_, units_;
  std::mt19937_64 rng_;
  // Ring buffer of observations, row-major: while filling, rows are appended; once full, row
  // head_ is the oldest and is overwritten next.
  std::vector<double> store_;
  std::vector<double> stamps_;
  std::size_t head_ = 0, store_size_ = 0;
  std::uint64_t store_version_ = 0;  // bumped by every stored observation
  Mixture mixture_;
  /// The structure mixture_'s covariances are in (map().covariance_type): params_.em's after a
  /// refit, the loaded map's after setMap.
  CovarianceType mixture_covariance_type_ = CovarianceType::Full;
  std::vector<std::uint32_t> ids_;
  std::uint32_t next_id_ = 0;
  Eigen::VectorXd entropy_, observation_count_;
  Eigen::MatrixXd store_resp_;        // responsibilities of the store at the last refit
  std::uint64_t store_resp_version_ = 0;
  std::size_t store_resp_evicted_ = 0;  // evicted_ then: rows evicted since = evicted_ - this
  std::vector<LineageEntry> lineage_;   // of the last refit (map().lineage)
  FitResult last_fit_;
  double newest_stamp_used_ = 0.0;
  // Search schedule (search_period): re-fits since the last search, the store version then.
  // A fresh object, setMap and setParams force a search at the next re-fit.
  int refits_since_search_ = 0;
  bool search_due_ = true;
  std::uint64_t searched_version_ = 0;
  Mixture searched_mixture_;  // the states the last search settled on
  double tau_ = 1.0;          // autocorrelation time of the last search (SampleSize::Effective)
  std::size_t received_ = 0, dropped_ = 0, evicted_ = 0, non_finite_ = 0, out_of_bounds_ = 0, out_of_range_ = 0;
  std::size_t covariance_floors_ = 0;
};

}  // namespace core
}  // namespace topo_em

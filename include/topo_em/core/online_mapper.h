// The mapper as one object: dynamic EM over a bounded store (dynamic_em.h) plus the transition
// probabilities between its states (transitions.h), producing a complete TopoMap. The mapper
// nodelet and the offline tool both run this, so live and offline maps are the same maps (the
// tool adds one searched re-fit at the end of a recording).
// Eigen + STL only.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/topo_map.h"
#include "topo_em/core/transitions.h"

namespace topo_em {
namespace core {

struct OnlineMapperParams {
  DynamicEmParams dynamic_em;     ///< the feature bounds in it set M
  TransitionParams transitions;
  /// Consecutive stored observations further apart than this are not counted as a transition
  /// (the robot was switched off, the bag paused) [s], > 0. Time going backwards (a rosbag loop)
  /// always breaks the sequence.
  double max_gap = 5.0;

  std::string validate() const;
};

/// When the mapper re-fits (the mapper nodelet's ~refit_* parameters). A re-fit is *due* after
/// `period_observations` observations and/or `period_seconds` of stamp time since the last due
/// one; a due re-fit *runs* only when the store has grown enough since the last re-fit that ran
/// (`growth`), or when that one is `max_interval` of stamp time old. Growth makes the total
/// re-fit work O(t) instead of O(t^2) while the store fills (each re-fit costs O(store)), and
/// the bound keeps a live map refreshing once the store is large.
struct RefitScheduleParams {
  int period_observations = 50;  ///< a re-fit is due after this many observations [observations], >= 1
  double period_seconds = 0.0;   ///< and/or after this much stamp time [s], >= 0; 0 = off
  /// A due re-fit runs when the observations since the last re-fit that ran are >= growth x
  /// the store size then [1], >= 0; 0 = every due re-fit runs (no growth rule).
  double growth = 0.25;
  /// ... or when this much stamp time has passed since the last re-fit that ran [s], >= 0;
  /// 0 = no bound (growth alone). 60 s: at 10 Hz the growth rule alone would leave 125 s
  /// between maps at a 5,000-observation store and 500 s at the full 20,000; with the bound a
  /// live map is at most ~60 s (plus one period) old, for one warm full-store re-fit a minute.
  double max_interval = 60.0;

  std::string validate() const;  ///< "" or what is wrong
};

/// The re-fit schedule of RefitScheduleParams. The mapper nodelet and the offline tool both
/// decide with it, one observation at a time whatever batches the nodelet's worker gets, so
/// their maps agree at every re-fit: it depends on the observation sequence, its stamps and the
/// store sizes only, never on wall time. A stamp going back (a rosbag loop) restarts both
/// clocks at it. The parameters are arguments of each call because dynamic_reconfigure may
/// change them between observations.
class RefitSchedule {
 public:
  enum class Decision {
    kNotDue,   ///< no re-fit due at this observation
    kRefit,    ///< due and runs: the caller re-fits now
    kSkipped,  ///< due, but the store has not grown enough and the last re-fit is recent
  };

  /// Counts one observation at `stamp` [s], after which the mapper's store holds `store_size`
  /// observations (DynamicEm::storeSize(): all-missing observations are not stored). kRefit
  /// counts as the re-fit having run at this observation.
  Decision observe(double stamp, std::size_t store_size, const RefitScheduleParams& params);

  /// Due re-fits left out so far (Decision::kSkipped).
  std::size_t skipped() const { return skipped_; }

 private:
  int since_due_ = 0;            // observations since the last due re-fit (run or skipped)
  double last_due_ = 0.0;        // stamp of that, or of the first observation [s]
  std::size_t since_run_ = 0;    // observations since the last re-fit that ran
  std::size_t store_at_run_ = 0;  // the store size at it (0 before the first)
  double last_run_ = 0.0;        // its stamp, or the first observation's [s]
  bool started_ = false;         // last_due_ and last_run_ hold a stamp (any finite one, negative too)
  std::size_t skipped_ = 0;
};

class OnlineMapper {
 public:
  /// params.validate() must be "" (else every refit() reports the problem and fits nothing).
  OnlineMapper(const OnlineMapperParams& params, const std::vector<std::string>& feature_names,
               const std::vector<std::string>& feature_units);

  const OnlineMapperParams& params() const { return params_; }
  const std::vector<std::string>& featureNames() const { return names_; }

  /// Stores an observation (size M, NaN = missing) taken at `stamp` [s]. O(M).
  void addObservation(const Eigen::VectorXd& observation, double stamp);

  /// Re-estimates the states (warm start), then the transitions from the store's
  /// responsibilities in time order, cut at gaps and time jumps. map() then returns the result.
  FitResult refit();
  /// See DynamicEm::requestSearch.
  void requestSearch() { em_.requestSearch(); }

  /// Replaces the map by a loaded one (its states become the warm start of the next refit;
  /// ids are kept, new ids continue after the largest). "" or why it was refused (feature names
  /// differ, invalid map); on refusal nothing changes.
  std::string setMap(const TopoMap& map);

  /// Run-time parameter change keeping the store and the states (see DynamicEm::setParams; a
  /// new entropy_mode shows in map() at once); "" or why it was refused.
  std::string setParams(const OnlineMapperParams& params);

  bool hasMap() const { return !map_.states.empty(); }
  /// The last estimated (or loaded) map, with transitions.
  const TopoMap& map() const { return map_; }
  const DynamicEm& dynamicEm() const { return em_; }
  /// Transition pairs skipped at gaps / time jumps in the last refit.
  std::size_t lastBreaks() const { return last_breaks_; }

  /// Indices t of the store where row t-1 -> t is not a transition (gap > max_gap or time back).
  static std::vector<std::size_t> segmentBreaks(const Eigen::VectorXd& stamps, double max_gap);

 private:
  OnlineMapperParams params_;
  std::vector<std::string> names_, units_;
  DynamicEm em_;
  TransitionEstimator transitions_;
  TopoMap map_;
  std::size_t last_breaks_ = 0;
};

}  // namespace core
}  // namespace topo_em

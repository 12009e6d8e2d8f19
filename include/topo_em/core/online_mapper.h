// The mapper as one object: dynamic EM over a bounded store (dynamic_em.h) plus the transition
// probabilities between its states (transitions.h), producing a complete TopoMap. The mapper
// nodelet and the offline tool both run this, so live and offline maps are the same maps (the
// tool adds one searched re-fit at the end of a recording).
// Eigen + STL only.
#pragma once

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

/// When to re-fit: after `period_observations` observations (>= 1) and/or `period_seconds` of
/// stamp time (0 = off) since the last re-fit; a stamp going back restarts the clock there. The
/// mapper nodelet and the offline tool both count with it, whatever batches the nodelet's worker
/// gets, so their maps agree at every re-fit. The periods are arguments of each call because
/// dynamic_reconfigure may change them between observations.
class RefitSchedule {
 public:
  /// Counts one observation at `stamp` [s]; true when a re-fit is due at it (the count and the
  /// clock then restart at this observation).
  bool observe(double stamp, int period_observations, double period_seconds);

 private:
  int since_ = 0;      // observations since the last re-fit
  double last_ = -1.0;  // stamp of the last re-fit, or of the first observation [s]; < 0: none yet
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

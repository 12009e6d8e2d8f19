#include "topo_em/core/online_mapper.h"

#include <cmath>

namespace topo_em {
namespace core {

std::string OnlineMapperParams::validate() const {
  std::string problem = dynamic_em.validate();
  if (problem.empty()) problem = transitions.validate();
  if (problem.empty() && !(std::isfinite(max_gap) && max_gap > 0.0)) problem = "max_gap must be finite and > 0";
  return problem;
}

namespace {
TransitionParams validTransitionParams(const TransitionParams& p) {
  // TransitionEstimator throws on invalid params; the mapper reports them through refit().
  return p.validate().empty() ? p : TransitionParams();
}
}  // namespace

OnlineMapper::OnlineMapper(const OnlineMapperParams& params, const std::vector<std::string>& feature_names,
                           const std::vector<std::string>& feature_units)
    : params_(params),
      names_(feature_names),
      units_(feature_units),
      em_(params.dynamic_em),
      transitions_(validTransitionParams(params.transitions)) {
  em_.setFeatureNames(names_, units_);
  map_.feature_names = names_;
  map_.feature_units = units_;
}

void OnlineMapper::addObservation(const Eigen::VectorXd& observation, double stamp) {
  em_.addObservation(observation, stamp);
}

std::vector<std::size_t> OnlineMapper::segmentBreaks(const Eigen::VectorXd& stamps, double max_gap) {
  std::vector<std::size_t> breaks;
  for (Eigen::Index t = 1; t < stamps.size(); ++t) {
    const double dt = stamps[t] - stamps[t - 1];
    if (!(dt >= 0.0 && dt <= max_gap)) breaks.push_back(static_cast<std::size_t>(t));
  }
  return breaks;
}

FitResult OnlineMapper::refit() {
  const std::string problem = params_.validate();
  if (!problem.empty()) {
    FitResult result;
    result.message = problem;
    return result;
  }
  FitResult result = em_.refit();
  if (!result.fitted) return result;
  TopoMap map = em_.map();
  const TransitionEstimate estimate =
      transitions_.estimate(em_.storeResponsibilities(), segmentBreaks(em_.storeStamps(), params_.max_gap));
  map.transitions = estimate.transitions;
  map.transition_counts = estimate.counts;
  last_breaks_ = estimate.pairs_at_breaks;
  map_ = std::move(map);
  return result;
}

std::string OnlineMapper::setParams(const OnlineMapperParams& params) {
  std::string problem = params.validate();
  if (problem.empty()) problem = em_.setParams(params.dynamic_em);
  if (!problem.empty()) return problem;
  params_ = params;
  transitions_ = TransitionEstimator(params.transitions);
  // A new entropy mode changed the states' entropies (DynamicEm::setParams); map_ shows them
  // now, not after the next refit. map_ and em_ hold the same states in the same order.
  if (hasMap()) {
    const TopoMap current = em_.map();
    map_.entropy_mode = current.entropy_mode;
    if (current.states.size() == map_.states.size())
      for (std::size_t j = 0; j < map_.states.size(); ++j) map_.states[j].entropy = current.states[j].entropy;
  }
  return "";
}

std::string OnlineMapper::setMap(const TopoMap& map) {
  if (map.feature_names != names_) return "the map's features differ from the mapper's";
  const std::string problem = map.validate();
  if (!problem.empty()) return problem;
  const std::string em_problem = em_.setMap(map);
  if (!em_problem.empty()) return em_problem;
  map_ = map;
  return "";
}

bool RefitSchedule::observe(double stamp, int period_observations, double period_seconds) {
  ++since_;
  if (last_ < 0.0 || stamp < last_) last_ = stamp;
  if (since_ < period_observations && !(period_seconds > 0.0 && stamp - last_ >= period_seconds)) return false;
  since_ = 0;
  last_ = stamp;
  return true;
}

}  // namespace core
}  // namespace topo_em

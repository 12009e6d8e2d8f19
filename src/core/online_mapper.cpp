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

std::string RefitScheduleParams::validate() const {
  if (period_observations < 1) return "refit_period_observations must be >= 1";
  if (!(std::isfinite(period_seconds) && period_seconds >= 0.0)) return "refit_period must be finite and >= 0";
  if (!(std::isfinite(growth) && growth >= 0.0)) return "refit_growth must be finite and >= 0";
  if (!(std::isfinite(max_interval) && max_interval >= 0.0)) return "refit_max_interval must be finite and >= 0";
  return "";
}

RefitSchedule::Decision RefitSchedule::observe(double stamp, std::size_t store_size, const RefitScheduleParams& params) {
  ++since_due_;
  ++since_run_;
  if (!started_ || stamp < last_due_) last_due_ = stamp;
  if (!started_ || stamp < last_run_) last_run_ = stamp;
  started_ = true;
  const bool due = since_due_ >= params.period_observations ||
                   (params.period_seconds > 0.0 && stamp - last_due_ >= params.period_seconds);
  if (!due) return Decision::kNotDue;
  since_due_ = 0;
  last_due_ = stamp;
  const bool grown = static_cast<double>(since_run_) >= params.growth * static_cast<double>(store_at_run_);
  const bool old = params.max_interval > 0.0 && stamp - last_run_ >= params.max_interval;
  if (!grown && !old) {
    ++skipped_;
    return Decision::kSkipped;
  }
  since_run_ = 0;
  store_at_run_ = store_size;
  last_run_ = stamp;
  return Decision::kRefit;
}

}  // namespace core
}  // namespace topo_em

#include "topo_em/core/hmm.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace topo_em {
namespace core {

namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

bool inClosed01(double v) { return v >= 0.0 && v <= 1.0; }

int argmax(const Eigen::VectorXd& v) {
  int best = 0;
  for (int j = 1; j < static_cast<int>(v.size()); ++j)
    if (v[j] > v[best]) best = j;
  return best;
}

// Elementwise log that maps 0 to -inf without a floating-point exception path.
Eigen::MatrixXd logOf(const Eigen::MatrixXd& m) {
  return m.unaryExpr([](double x) { return x > 0.0 ? std::log(x) : kNegInf; });
}

// What viterbi() and smooth() share: the model of map + params, and T x N raw log emissions, with rows
// whose every emission underflowed set to 0 (treated as missing) and counted.
std::string offlineEmissions(const TopoMap& map, const HmmParams& params, const Eigen::MatrixXd& observations,
                             HmmModel* model_out, Eigen::MatrixXd* log_b, std::size_t* unlikely_rows,
                             std::size_t* infinite_features) {
  const std::string error = HmmModel::build(map, params, model_out);
  if (!error.empty()) return error;
  const HmmModel& model = *model_out;
  if (observations.cols() != model.num_features) {
    std::ostringstream err;
    err << "observations have " << observations.cols() << " columns, the map " << model.num_features << " features";
    return err.str();
  }
  const Eigen::Index t_rows = observations.rows();
  log_b->resize(t_rows, model.numStates());
  Eigen::VectorXd o, e;
  for (Eigen::Index t = 0; t < t_rows; ++t) {
    o = observations.row(t).transpose();
    *infinite_features += static_cast<std::size_t>(sanitizeObservation(&o));
    model.logEmissions(o, &e);
    if (e.maxCoeff() == kNegInf) {
      ++*unlikely_rows;
      e.setZero();
    }
    log_b->row(t) = e.transpose();
  }
  return "";
}

}  // namespace

std::string HmmParams::validate() const {
  std::ostringstream err;
  if (!inClosed01(default_self_transition))
    err << "default_self_transition must be in [0, 1] (is " << default_self_transition << "); ";
  if (!(transition_floor >= 0.0 && transition_floor < 1.0))
    err << "transition_floor must be in [0, 1) (is " << transition_floor << "); ";
  if (!(new_state_prior >= 0.0 && new_state_prior < 1.0))
    err << "new_state_prior must be in [0, 1) (is " << new_state_prior << "); ";
  if (!(max_log_emission_ratio > 0.0))  // +inf allowed: no floor
    err << "max_log_emission_ratio must be > 0 (is " << max_log_emission_ratio << "); ";
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

std::string HmmModel::build(const TopoMap& map, const HmmParams& params, HmmModel* model) {
  std::string err = params.validate();
  if (!err.empty()) return "invalid HMM parameters: " + err;
  err = map.validate();
  if (!err.empty()) return "invalid map: " + err;
  const int n = map.numStates();
  if (n == 0) return "map has no states";

  HmmModel m;
  m.num_features = map.numFeatures();
  m.ids.reserve(static_cast<std::size_t>(n));
  m.emissions.reserve(static_cast<std::size_t>(n));
  m.initial.resize(n);
  for (int j = 0; j < n; ++j) {
    const MapState& s = map.states[static_cast<std::size_t>(j)];
    m.ids.push_back(s.id);
    m.emissions.emplace_back(s.mean, s.covariance);
    if (!m.emissions.back().ok()) return "state " + std::to_string(s.id) + ": covariance has no Cholesky factor";
    m.initial[j] = params.initial_belief_from_weights ? s.weight : 1.0;
  }
  const double initial_sum = m.initial.sum();
  if (initial_sum > 0.0) m.initial /= initial_sum;
  else m.initial.setConstant(1.0 / n);  // all weights zero: nothing to prefer
  const double eps = params.transition_floor;
  m.initial = (1.0 - eps) * m.initial.array() + eps / n;

  if (map.transitions.size() == 0) {
    if (n == 1) {
      m.transitions = Eigen::MatrixXd::Ones(1, 1);
    } else {
      m.transitions = Eigen::MatrixXd::Constant(n, n, (1.0 - params.default_self_transition) / (n - 1));
      m.transitions.diagonal().setConstant(params.default_self_transition);
    }
  } else {
    m.transitions = map.transitions;
  }
  m.transitions = (1.0 - eps) * m.transitions.array() + eps / n;
  // validate() allows rows off by 1e-6; make them exact so beliefs keep summing to 1.
  for (int i = 0; i < n; ++i) m.transitions.row(i) /= m.transitions.row(i).sum();
  *model = std::move(m);
  return "";
}

void HmmModel::logEmissions(const Eigen::VectorXd& o, Eigen::VectorXd* log_b) const {
  const int n = numStates();
  log_b->resize(n);
  const bool complete = countObserved(o) == num_features;
  for (int j = 0; j < n; ++j) {
    const Gaussian& g = emissions[static_cast<std::size_t>(j)];
    const double e = complete ? g.logPdfComplete(o) : g.logPdf(o);
    (*log_b)[j] = std::isnan(e) ? kNegInf : e;
  }
}

int sanitizeObservation(Eigen::VectorXd* o) {
  int n = 0;
  for (Eigen::Index k = 0; k < o->size(); ++k) {
    if (std::isinf((*o)[k])) {
      (*o)[k] = std::numeric_limits<double>::quiet_NaN();
      ++n;
    }
  }
  return n;
}

const char* toString(HmmUpdateStatus status) {
  switch (status) {
    case HmmUpdateStatus::kUpdated: return "updated";
    case HmmUpdateStatus::kPredictionOnly: return "prediction_only";
    case HmmUpdateStatus::kAllUnlikely: return "all_unlikely";
    case HmmUpdateStatus::kNoMap: return "no_map";
    case HmmUpdateStatus::kWrongSize: return "wrong_size";
  }
  return "unknown";
}

HmmFilter::HmmFilter(const HmmParams& params) : params_(params) {
  const std::string err = params_.validate();
  if (!err.empty()) throw std::invalid_argument("HmmParams: " + err);
}

void HmmFilter::setInitialBelief() {
  belief_ = model_.initial;
  at_start_ = true;
}

std::string HmmFilter::setMap(const TopoMap& map) {
  HmmModel next;
  const std::string err = HmmModel::build(map, params_, &next);
  if (!err.empty()) return err;

  const int n = next.numStates();
  Eigen::VectorXd carried = Eigen::VectorXd::Zero(n);
  std::vector<bool> is_new(static_cast<std::size_t>(n), true);
  int n_new = 0;
  for (int j = 0; j < n; ++j) {
    const auto it = std::find(model_.ids.begin(), model_.ids.end(), next.ids[static_cast<std::size_t>(j)]);
    if (it != model_.ids.end()) {
      carried[j] = belief_[static_cast<Eigen::Index>(it - model_.ids.begin())];
      is_new[static_cast<std::size_t>(j)] = false;
    } else {
      ++n_new;
    }
  }
  model_ = std::move(next);
  log_b_.resize(n);

  const double carried_sum = carried.sum();
  // Below this the surviving mass is round-off of a belief that sat in removed states.
  if (!(carried_sum > 1e-300) || !std::isfinite(carried_sum)) {
    setInitialBelief();
    return "";
  }
  double prior = params_.new_state_prior;
  if (n_new > 0 && n_new * prior >= 1.0) prior = 0.5 / n_new;
  belief_ = carried * ((1.0 - n_new * prior) / carried_sum);
  for (int j = 0; j < n; ++j)
    if (is_new[static_cast<std::size_t>(j)]) belief_[j] = prior;
  belief_ /= belief_.sum();
  return "";
}

void HmmFilter::reset() {
  if (hasMap()) setInitialBelief();
  steps_ = 0;
  unlikely_steps_ = 0;
  log_likelihood_ = 0.0;
}

HmmUpdate HmmFilter::makeResult(HmmUpdateStatus status) const {
  HmmUpdate r;
  r.status = status;
  if (!hasMap()) return r;
  r.belief = belief_;
  r.best_index = argmax(belief_);
  r.best_id = model_.ids[static_cast<std::size_t>(r.best_index)];
  r.best_probability = belief_[r.best_index];
  return r;
}

HmmUpdate HmmFilter::update(const Eigen::VectorXd& o_in) {
  if (!hasMap()) return makeResult(HmmUpdateStatus::kNoMap);
  if (o_in.size() != model_.num_features) return makeResult(HmmUpdateStatus::kWrongSize);

  Eigen::VectorXd o = o_in;
  const int infinite = sanitizeObservation(&o);
  const int observed = countObserved(o);

  // Predict: P(s_t = j | o_1..t-1) = sum_i A'_ij alpha_{t-1}(i).
  Eigen::VectorXd predicted = belief_;
  if (!at_start_) {
    predicted = model_.transitions.transpose() * belief_;
    predicted /= predicted.sum();  // A' row-stochastic: only round-off to remove
  }
  at_start_ = false;
  ++steps_;

  HmmUpdateStatus status = HmmUpdateStatus::kPredictionOnly;
  double log_predictive = 0.0;
  if (observed > 0) {
    model_.logEmissions(o, &log_b_);
    const double max_e = log_b_.maxCoeff();
    status = HmmUpdateStatus::kAllUnlikely;
    if (max_e > kNegInf) {
      // Raw likelihood ratios for the predictive density; floored ones for the belief.
      const Eigen::ArrayXd ratio = (log_b_.array() - max_e).exp();
      const double raw_mass = (predicted.array() * ratio).sum();
      const Eigen::ArrayXd floored = (log_b_.array() - max_e).max(-params_.max_log_emission_ratio).exp();
      Eigen::VectorXd posterior = (predicted.array() * floored).matrix();
      const double mass = posterior.sum();
      if (mass > 0.0 && std::isfinite(mass) && raw_mass > 0.0) {
        belief_ = posterior / mass;
        log_predictive = max_e + std::log(raw_mass);
        status = HmmUpdateStatus::kUpdated;
      }
    }
  }
  if (status != HmmUpdateStatus::kUpdated) belief_ = predicted;
  if (status == HmmUpdateStatus::kAllUnlikely) {
    ++unlikely_steps_;
    log_predictive = std::numeric_limits<double>::lowest();
  }
  if (status == HmmUpdateStatus::kUpdated) log_likelihood_ += log_predictive;

  HmmUpdate r = makeResult(status);
  r.log_predictive = log_predictive;
  r.observed_features = observed;
  r.infinite_features = infinite;
  return r;
}

ViterbiResult viterbi(const TopoMap& map, const Eigen::MatrixXd& observations, const HmmParams& params) {
  ViterbiResult r;
  HmmModel model;
  Eigen::MatrixXd log_b;
  r.error = offlineEmissions(map, params, observations, &model, &log_b, &r.unlikely_rows, &r.infinite_features);
  if (!r.error.empty()) return r;
  const Eigen::Index t_rows = observations.rows();
  const int n = model.numStates();
  if (t_rows == 0) return r;

  const Eigen::MatrixXd log_a = logOf(model.transitions);
  // delta_t(j) = max_i [delta_{t-1}(i) + log a_ij] + log b_j(o_t)   (Rabiner eq. 33a)
  Eigen::VectorXd delta = logOf(model.initial).array() + log_b.row(0).transpose().array();
  Eigen::VectorXd next(n);
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic> back(t_rows, n);  // psi_t(j), eq. 33b
  back.row(0).setConstant(-1);
  for (Eigen::Index t = 1; t < t_rows; ++t) {
    for (int j = 0; j < n; ++j) {
      int best = 0;
      double best_v = delta[0] + log_a(0, j);
      for (int i = 1; i < n; ++i) {
        const double v = delta[i] + log_a(i, j);
        if (v > best_v) {
          best_v = v;
          best = i;
        }
      }
      back(t, j) = best;
      next[j] = best_v + log_b(t, j);
    }
    delta.swap(next);
  }
  const int last = argmax(delta);
  if (!(delta[last] > kNegInf)) {
    r.error = "no state sequence has non-zero probability under this map";
    return r;
  }
  r.log_probability = delta[last];
  r.path.assign(static_cast<std::size_t>(t_rows), 0);
  r.path.back() = last;
  for (Eigen::Index t = t_rows - 1; t > 0; --t)
    r.path[static_cast<std::size_t>(t - 1)] = back(t, r.path[static_cast<std::size_t>(t)]);
  return r;
}

SmootherResult smooth(const TopoMap& map, const Eigen::MatrixXd& observations, const HmmParams& params) {
  SmootherResult r;
  HmmModel model;
  Eigen::MatrixXd log_b;
  r.error = offlineEmissions(map, params, observations, &model, &log_b, &r.unlikely_rows, &r.infinite_features);
  if (!r.error.empty()) return r;
  const Eigen::Index t_rows = observations.rows();
  const int n = model.numStates();
  r.posteriors.resize(t_rows, n);
  if (t_rows == 0) return r;

  // Per-row likelihood ratios b_j(o_t) / max_k b_k(o_t) and the maxima kept aside: the scaled
  // recursions only ever see numbers in [0, 1].
  Eigen::VectorXd row_max(t_rows);
  Eigen::MatrixXd ratio(t_rows, n);
  for (Eigen::Index t = 0; t < t_rows; ++t) {
    row_max[t] = log_b.row(t).maxCoeff();
    ratio.row(t) = (log_b.row(t).array() - row_max[t]).exp();
  }

  // Forward, scaled: alpha_hat_t = alpha_t / c_t, log p(O) = sum_t (log c_t + row_max_t).
  Eigen::MatrixXd alpha(t_rows, n);
  Eigen::VectorXd scale(t_rows);
  Eigen::VectorXd a = model.initial.array() * ratio.row(0).transpose().array();
  for (Eigen::Index t = 0; t < t_rows; ++t) {
    if (t > 0) a = (model.transitions.transpose() * alpha.row(t - 1).transpose()).array() * ratio.row(t).transpose().array();
    scale[t] = a.sum();
    if (!(scale[t] > 0.0)) {
      r.error = "no state sequence has non-zero probability under this map (row " + std::to_string(t) + ")";
      r.posteriors.resize(0, 0);
      return r;
    }
    alpha.row(t) = a.transpose() / scale[t];
  }
  r.log_likelihood = scale.array().log().sum() + row_max.sum();

  // Backward with the same scales; gamma_t ∝ alpha_hat_t .* beta_hat_t (Rabiner eq. 27).
  Eigen::VectorXd beta = Eigen::VectorXd::Ones(n);
  for (Eigen::Index t = t_rows - 1; t >= 0; --t) {
    if (t < t_rows - 1) {
      const Eigen::VectorXd weighted = ratio.row(t + 1).transpose().array() * beta.array();
      beta = model.transitions * weighted / scale[t + 1];
    }
    Eigen::VectorXd g = alpha.row(t).transpose().array() * beta.array();
    r.posteriors.row(t) = g.transpose() / g.sum();
  }
  return r;
}

}  // namespace core
}  // namespace topo_em

#include "topo_em/core/dynamic_em.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include <math.h>  // lgamma_r

#include <Eigen/Cholesky>

#include "topo_em/core/autocorrelation.h"
#include "topo_em/core/gaussian.h"
#include "topo_em/core/marginal_whitener.h"
#include "topo_em/core/state_matching.h"

namespace topo_em {
namespace core {

namespace {

// An observation is novel when every state produces one at least as far from its mean with
// probability below this (outside every state's 99.9 % region).
constexpr double kNoveltyTail = 1e-3;
// SampleSize::Effective (dynamic_em.h): a search about to stop searches on when tau re-estimated
// from the richest model it fitted (more states than the model tau came from) is below
// tau / this, at most kTauRefineRounds times. 1.25: the estimate's own spread for a store of a few
// thousand observations is ~10 %, so a smaller ratio would re-search on noise; the rounds are
// bounded because each costs a full search.
constexpr double kTauRefineRatio = 1.25;
constexpr int kTauRefineRounds = 2;

double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Regularised upper incomplete gamma Q(a, x) = Gamma(a, x) / Gamma(a) (Numerical Recipes 6.2:
// series below a + 1, Lentz continued fraction above).
double upperRegularizedGamma(double a, double x) {
  if (!(x > 0.0)) return 1.0;
  if (!std::isfinite(x)) return 0.0;
  // lgamma_r (glibc), not std::lgamma, which writes the global signgam: a data race between the
  // re-fit threads of two mappers in one manager. a > 0 here, so the sign is +.
  int sign = 0;
  const double log_prefix = -x + a * std::log(x) - ::lgamma_r(a, &sign);
  if (x < a + 1.0) {
    double ap = a, sum = 1.0 / a, del = sum;
    for (int n = 0; n < 500; ++n) {
      ap += 1.0;
      del *= x / ap;
      sum += del;
      if (std::abs(del) < std::abs(sum) * 1e-15) break;
    }
    return std::clamp(1.0 - sum * std::exp(log_prefix), 0.0, 1.0);
  }
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 500; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < 1e-15) break;
  }
  return std::clamp(std::exp(log_prefix) * h, 0.0, 1.0);
}

// A candidate map during one refit.
struct Model {
  Mixture mixture;
  Eigen::MatrixXd resp;            // t x N of the store
  Eigen::VectorXd entropy;
  EmReport em;
  double bic = 0.0;
  int numStates() const { return mixture.numStates(); }
};

// The state whose removal costs the least likelihood without re-fitting, the removal trial's
// choice: L(S) - L(S without j) = -sum_i log(1 - w_ij) + t log(1 - c_j), w the t x N
// responsibilities of the t used rows.
int cheapestRemoval(const Eigen::VectorXd& weights, const Eigen::MatrixXd& w, std::size_t t) {
  int best = 0;
  double best_loss = std::numeric_limits<double>::infinity();
  for (int j = 0; j < w.cols(); ++j) {
    double loss = static_cast<double>(t) * std::log1p(-std::min(weights[j], 1.0 - 1e-16));
    for (Eigen::Index i = 0; i < w.rows(); ++i) loss -= std::log(std::max(1.0 - w(i, j), 1e-300));
    if (loss < best_loss) {
      best_loss = loss;
      best = j;
    }
  }
  return best;
}

Mixture removeState(const Mixture& mix, int j) {
  Mixture out;
  const int n = mix.numStates();
  out.weights.resize(n - 1);
  for (int k = 0, r = 0; k < n; ++k) {
    if (k == j) continue;
    out.weights[r++] = mix.weights[k];
    out.means.push_back(mix.means[static_cast<std::size_t>(k)]);
    out.covariances.push_back(mix.covariances[static_cast<std::size_t>(k)]);
  }
  const double s = out.weights.sum();
  if (s > 0.0) out.weights /= s;
  else out.weights.setConstant(1.0 / (n - 1));
  return out;
}


// Chi-square tails Q(k_i/2, d2_ij/2) of rows first.. of x under each state of mix: the
// probability that state j produces an observation at least as far (Mahalanobis d2 over the k_i
// observed features) from its mean as o_i. A row with nothing observed gets NaN.
Eigen::MatrixXd chiSquareTails(const Eigen::MatrixXd& x, Eigen::Index first, const Mixture& mix) {
  const int n = mix.numStates();
  Eigen::MatrixXd tail(x.rows() - first, n);
  MarginalWhitener whitener(mix);
  for (Eigen::Index i = first; i < x.rows(); ++i) {
    if (!whitener.setRow(x.row(i))) {
      tail.row(i - first).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    const double dof = 0.5 * static_cast<double>(whitener.observed().size());
    for (int j = 0; j < n; ++j) {
      const Eigen::VectorXd* d = whitener.whiten(j);
      // A state whose covariance over the row's features is not positive definite (never for a
      // fitted mixture: its covariances are floored SPD) explains nothing: tail 0.
      tail(i - first, j) = d ? upperRegularizedGamma(dof, 0.5 * d->squaredNorm()) : 0.0;
    }
  }
  return tail;
}

}  // namespace

std::string toString(EntropyMode mode) { return mode == EntropyMode::Paper ? "paper" : "normalized"; }

std::string toString(SampleSize size) { return size == SampleSize::Independent ? "independent" : "effective"; }

std::string toString(NewStateInit init) {
  switch (init) {
    case NewStateInit::Combination: return "combination";
    case NewStateInit::Uniform: return "uniform";
    case NewStateInit::PoorlyRepresented: return "poorly_represented";
  }
  return "unknown";
}

std::string DynamicEmParams::validate() const {
  std::ostringstream err;
  const Eigen::Index m = feature_lower.size();
  if (m == 0) err << "feature_lower/feature_upper must give the M sensor bounds; ";
  if (feature_upper.size() != m) err << "feature_upper has " << feature_upper.size() << " entries, feature_lower " << m << "; ";
  else if (m > 0 && !usableFeatureBounds(feature_lower, feature_upper, m))
    err << "feature bounds must be finite, |bound| <= " << kMaxFeatureMagnitude << ", upper - lower >= "
        << kMinFeatureSpan << "; ";
  const std::string em_err = em.validate();
  if (!em_err.empty()) err << "em: " << em_err << "; ";
  if (em.feature_resolution.size() != 0 && em.feature_resolution.size() != m)
    err << "em.feature_resolution must be empty or of size M; ";
  if (initial_states < 1) err << "initial_states must be >= 1; ";
  if (max_states < initial_states) err << "max_states must be >= initial_states; ";
  if (!(lineage_min_fraction > 0.0 && lineage_min_fraction <= 1.0)) err << "lineage_min_fraction must be in (0, 1]; ";
  if (!std::isfinite(entropy_threshold)) err << "entropy_threshold must be finite; ";
  if (entropy_mode == EntropyMode::Paper && entropy_threshold > 0.0)
    err << "entropy_threshold must be <= 0 in paper mode (sum_i w log w is <= 0); ";
  if (!(penalty_factor > 0.0) || !std::isfinite(penalty_factor)) err << "penalty_factor must be > 0; ";
  if (oscillation_interval < 1) err << "oscillation_interval must be >= 1; ";
  if (oscillation_threshold < 0) err << "oscillation_threshold must be >= 0; ";
  if (max_outer_steps < 1) err << "max_outer_steps must be >= 1; ";
  if (search_period < 1) err << "search_period must be >= 1; ";
  if (!(search_fraction > 0.0 && search_fraction <= 1.0)) err << "search_fraction must be in (0, 1]; ";
  if (novelty_observations < 1) err << "novelty_observations must be >= 1; ";
  if (store_capacity < 2) err << "store_capacity must be >= 2; ";
  if (min_observations < 1) err << "min_observations must be >= 1; ";
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

DynamicEm::DynamicEm(DynamicEmParams params)
    : params_(std::move(params)), params_error_(params_.validate()), rng_(params_.seed) {
  const int m = dimension();
  for (int k = 0; k < m; ++k) {
    names_.push_back("f" + std::to_string(k));
    units_.push_back("");
  }
}

bool DynamicEm::setFeatureNames(const std::vector<std::string>& names, const std::vector<std::string>& units) {
  if (static_cast<int>(names.size()) != dimension() || static_cast<int>(units.size()) != dimension()) return false;
  names_ = names;
  units_ = units;
  return true;
}

void DynamicEm::addObservation(const Eigen::VectorXd& observation, double stamp) {
  ++received_;
  const int m = dimension();
  // A non-finite stamp would become the map's stamp and break the transitions' time order.
  if (!params_error_.empty() || observation.size() != m || !std::isfinite(stamp)) {
    ++dropped_;
    return;
  }
  std::size_t out_of_bounds = 0;
  const Eigen::VectorXd row = usableValues(observation, &non_finite_, &out_of_range_, &out_of_bounds);
  if (countObserved(row) == 0) {
    ++dropped_;
    return;
  }
  out_of_bounds_ += out_of_bounds;
  const double* dst = row.data();
  const std::size_t mm = static_cast<std::size_t>(m);
  if (store_size_ < params_.store_capacity) {
    store_.insert(store_.end(), dst, dst + m);
    stamps_.push_back(stamp);
    ++store_size_;
  } else {
    // Oldest first: the store stays one contiguous time window, which the transition
    // estimate needs, and the map follows the environment as it changes (section 3.2).
    std::copy(dst, dst + m, store_.begin() + static_cast<std::ptrdiff_t>(head_ * mm));
    stamps_[head_] = stamp;
    head_ = (head_ + 1) % store_size_;
    ++evicted_;
  }
  ++store_version_;
}

Eigen::VectorXd DynamicEm::usableValues(const Eigen::VectorXd& observation, std::size_t* non_finite,
                                        std::size_t* out_of_range, std::size_t* out_of_bounds) const {
  Eigen::VectorXd row = observation;
  for (Eigen::Index k = 0; k < row.size(); ++k) {
    const double lo = params_.feature_lower[k], hi = params_.feature_upper[k];
    if (!std::isfinite(row[k])) {
      if (!isMissing(row[k])) ++*non_finite;
      row[k] = std::numeric_limits<double>::quiet_NaN();
    } else if (!inUsableRange(row[k], true, lo, hi)) {
      // Stored as NaN, so the store holds only what EmData uses (and the count is made once).
      ++*out_of_range;
      row[k] = std::numeric_limits<double>::quiet_NaN();
    } else if (row[k] < lo || row[k] > hi) {
      ++*out_of_bounds;
    }
  }
  return row;
}

Eigen::MatrixXd DynamicEm::storeMatrix() const {
  const int m = dimension();
  Eigen::MatrixXd x(static_cast<Eigen::Index>(store_size_), m);
  for (std::size_t r = 0; r < store_size_; ++r) {
    const std::size_t src = (head_ + r) % store_size_;
    for (int k = 0; k < m; ++k)
      x(static_cast<Eigen::Index>(r), k) = store_[src * static_cast<std::size_t>(m) + static_cast<std::size_t>(k)];
  }
  return x;
}

Eigen::VectorXd DynamicEm::storeStamps() const {
  Eigen::VectorXd s(static_cast<Eigen::Index>(store_size_));
  for (std::size_t r = 0; r < store_size_; ++r) s[static_cast<Eigen::Index>(r)] = stamps_[(head_ + r) % store_size_];
  return s;
}

FitResult DynamicEm::refit() {
  FitResult res;
  if (!params_error_.empty()) {
    res.message = "invalid parameters: " + params_error_;
    return res;
  }
  const Eigen::MatrixXd x = storeMatrix();
  const EmData data(x, params_.feature_lower, params_.feature_upper);
  const std::size_t t = data.usedRows();
  if (t < params_.min_observations) {
    res.message = "only " + std::to_string(t) + " usable observations, need " + std::to_string(params_.min_observations);
    return res;
  }
  const ExpectationMaximization em(params_.em);
  const int m = dimension();
  const bool paper = params_.entropy_mode == EntropyMode::Paper;
  const bool effective = params_.sample_size == SampleSize::Effective;
  // tau of the comparisons (dynamic_em.h "Correlated observations"): the last search's until this
  // refit's search estimates it; fixed within one search.
  double tau = effective ? tau_ : 1.0;
  const AutocorrelationParams tau_params;
  auto clampTau = [&](double v) {  // a tau from a larger store must still leave t / tau >= 10
    return std::clamp(v, 1.0, std::max(1.0, static_cast<double>(t) / tau_params.min_effective_observations));
  };
  tau = clampTau(tau);
  auto score = [&](double log_likelihood, int num_states) {
    return -2.0 * log_likelihood / tau +
           params_.penalty_factor * mixtureParameterCount(num_states, m, params_.em.covariance_type) *
               std::log(static_cast<double>(t) / tau);
  };

  auto stabilise = [&](const Mixture& init) {
    Model md;
    EmResult r = em.fit(data, init);
    md.mixture = std::move(r.mixture);
    md.resp = std::move(r.responsibilities);
    md.em = r.report;
    // The store holds no all-missing row (addObservation drops them), so every row counts.
    md.entropy = paper ? paperEntropy(md.resp) : normalizedEntropy(md.resp);
    md.bic = score(md.em.log_likelihood, md.numStates());
    res.covariance_floors += md.em.covariance_floors;
    res.empty_state_updates += md.em.empty_state_updates;
    res.state_count_history.push_back(md.numStates());
    ++res.outer_steps;
    return md;
  };
  auto lowEntropy = [&](const Model& md) {  // index of the lowest H_j <= H_min, or -1
    int worst = -1;
    for (int j = 0; j < md.numStates(); ++j)
      if (md.entropy[j] <= params_.entropy_threshold && (worst < 0 || md.entropy[j] < md.entropy[worst])) worst = j;
    return worst;
  };

  // Warm start from the current states, or the paper's initialisation the first time.
  Model cur;
  if (mixture_.numStates() == 0) {
    const Mixture init = ExpectationMaximization::paperInitialisation(
        params_.initial_states, params_.feature_lower, params_.feature_upper, data, rng_());
    cur = stabilise(init);
  } else {
    // max_states may have been lowered (setParams) or a loaded map may hold more (setMap):
    // remove the cheapest state until it fits, re-reading the responsibilities after each.
    Mixture warm = mixture_;
    while (warm.numStates() > params_.max_states) {
      warm = removeState(warm, cheapestRemoval(warm.weights, em.responsibilities(data, warm), t));
      ++res.max_states_removals;
    }
    cur = stabilise(warm);
  }

  // Steps 2-4 only when they may change the map (DynamicEmParams::search_period): 50 new
  // observations among thousands move a settled map's optimum little, and the trials cost
  // ~8 stabilisations from far-off starts (90 % of a re-fit) to confirm it again.
  // The rows stored since the last search: the newest (all of the store if it turned over).
  const std::uint64_t fresh = std::min<std::uint64_t>(store_version_ - searched_version_, x.rows());
  bool search = search_due_ || refits_since_search_ + 1 >= params_.search_period ||
                static_cast<double>(fresh) >= params_.search_fraction * static_cast<double>(x.rows()) ||
                (cur.numStates() > 1 && lowEntropy(cur) >= 0);
  if (!search) {
    const Eigen::MatrixXd tail = chiSquareTails(x, x.rows() - static_cast<Eigen::Index>(fresh), searched_mixture_);
    for (Eigen::Index i = 0; i < tail.rows(); ++i)
      if (!std::isnan(tail(i, 0)) && tail.row(i).maxCoeff() < kNoveltyTail) ++res.novel_observations;
    search = res.novel_observations >= params_.novelty_observations;
  }
  res.searched = search;
  // tau of the residuals of md's states, for the comparisons that follow (autocorrelation.h).
  auto estimateTau = [&](const Model& md) {
    ++res.autocorrelation_estimates;
    const Eigen::MatrixXd z = standardisedResiduals(x, md.mixture, md.resp);
    return clampTau(integratedAutocorrelationTime(z, tau_params).tau);
  };
  int tau_states = cur.numStates();  // states of the model tau came from
  if (search && effective) {
    tau = estimateTau(cur);
    cur.bic = score(cur.em.log_likelihood, cur.numStates());
  }

  std::vector<int> window;  // N of the trials since the last accepted change
  bool removal_tried = false;
  auto settled = [&]() {
    if (static_cast<int>(window.size()) < params_.oscillation_interval) return false;
    for (int n : window)
      if (std::abs(n - cur.numStates()) > params_.oscillation_threshold) return false;
    return true;
  };
  auto accept = [&](Model md) {
    cur = std::move(md);
    window.clear();
    removal_tried = false;
  };
  // When the search would stop: the states tau came from may lack a place, whose unexplained
  // observations inflate tau. tau from the richest model this search fitted (the result or a
  // refused addition trial without a state at or below H_min; dynamic_em.h); true = that lowered
  // tau markedly, search on with it.
  int tau_rounds = 0;
  Model richest;  // mixture and resp only
  auto noteTrial = [&](const Model& md) {
    if (effective && md.numStates() > std::max(richest.numStates(), cur.numStates()) && lowEntropy(md) < 0) {
      richest.mixture = md.mixture;
      richest.resp = md.resp;
    }
  };
  auto refineTau = [&]() {
    const Model& from = richest.numStates() > cur.numStates() ? richest : cur;
    if (!effective || tau_rounds >= kTauRefineRounds || from.numStates() <= tau_states) return false;
    ++tau_rounds;
    const double refined = estimateTau(from);
    tau_states = from.numStates();
    if (!(refined * kTauRefineRatio < tau)) return false;
    tau = refined;
    cur.bic = score(cur.em.log_likelihood, cur.numStates());
    window.clear();
    removal_tried = false;
    return true;
  };

  while (search) {
    if (res.outer_steps >= params_.max_outer_steps) {
      res.hit_outer_cap = true;
      break;
    }
    // Section 3.2: a state with H_j <= H_min is removed (the lowest first), then re-stabilise.
    const int worst = cur.numStates() > 1 ? lowEntropy(cur) : -1;
    if (worst >= 0) {
      ++res.entropy_removals;
      accept(stabilise(removeState(cur.mixture, worst)));
      continue;
    }
    bool tried = false;
    // Removal trial: the state whose loss costs the least likelihood without re-fitting
    // (cheapestRemoval). Done once per model: it is deterministic, repeating it would give the
    // same answer.
    if (!removal_tried && cur.numStates() > 1) {
      removal_tried = true;
      tried = true;
      Model trial = stabilise(removeState(cur.mixture, cheapestRemoval(cur.mixture.weights, cur.resp, t)));
      window.push_back(trial.numStates());
      if (trial.bic < cur.bic) {
        ++res.accepted_removals;
        accept(std::move(trial));
        continue;
      }
      ++res.rejected_removals;
      if (settled()) {
        if (refineTau()) continue;
        res.stopped_by_oscillation = true;
        break;
      }
    }
    if (res.outer_steps >= params_.max_outer_steps) {
      res.hit_outer_cap = true;
      break;
    }
    // Addition trial (section 3.3), kept when it "improved the representation": a lower
    // penalised score and no state of the new model at or below H_min.
    if (cur.numStates() < params_.max_states) {
      tried = true;
      const int n = cur.numStates();
      Eigen::VectorXd mu(m);
      NewStateInit mode = params_.new_state_init;
      double total_weight = 0.0;  // PoorlyRepresented: sum of the draw weights (0 = fell back)
      if (mode == NewStateInit::Combination && n < 2) {
        ++res.init_fallbacks;
        mode = NewStateInit::PoorlyRepresented;
      }
      if (mode == NewStateInit::Combination) {
        // N_sel uniform in {2, .., N-1} (2 when N = 2), the states uniformly without
        // replacement, convex weights uniform on the simplex.
        const int hi = std::max(2, n - 1);
        const int nsel = 2 + static_cast<int>(uniform01(rng_) * (hi - 1));
        std::vector<int> idx(static_cast<std::size_t>(n));
        std::iota(idx.begin(), idx.end(), 0);
        for (int a = 0; a < nsel; ++a) {
          const int b = a + static_cast<int>(uniform01(rng_) * (n - a));
          std::swap(idx[static_cast<std::size_t>(a)], idx[static_cast<std::size_t>(b)]);
        }
        Eigen::VectorXd alpha(nsel);
        for (int a = 0; a < nsel; ++a) alpha[a] = -std::log(1.0 - uniform01(rng_));
        alpha /= alpha.sum();
        mu.setZero();
        for (int a = 0; a < nsel; ++a) mu += alpha[a] * cur.mixture.means[static_cast<std::size_t>(idx[static_cast<std::size_t>(a)])];
      } else if (mode == NewStateInit::Uniform) {
        for (int k = 0; k < m; ++k)
          mu[k] = params_.feature_lower[k] + (params_.feature_upper[k] - params_.feature_lower[k]) * uniform01(rng_);
      } else {
        // "1 - P(O|S)": P(o_i|S) is read as the probability that the state explaining o_i would
        // produce an observation at least as far from its mean, sum_j w_ij Q(k_i/2, d2_ij/2)
        // with d2 the Mahalanobis distance over the k_i observed features (chi-square tail).
        // It is in [0, 1], unit-free, near 0 in the tails and between places, near 1 at a
        // state's centre. o_i is drawn with probability ~ 1 - P(o_i|S); its missing features
        // are filled by the conditional mean under its most responsible state.
        const Eigen::MatrixXd tail = chiSquareTails(x, 0, cur.mixture);
        Eigen::VectorXd weight = Eigen::VectorXd::Zero(x.rows());
        for (Eigen::Index i = 0; i < x.rows(); ++i) {
          if (std::isnan(tail(i, 0))) continue;
          double p = 0.0;
          for (int j = 0; j < n; ++j) p += cur.resp(i, j) * tail(i, j);
          weight[i] = std::clamp(1.0 - p, 0.0, 1.0);
        }
        const double total = weight.sum();
        total_weight = total;
        if (!(total > 0.0)) {
          ++res.init_fallbacks;
          for (int k = 0; k < m; ++k)
            mu[k] = params_.feature_lower[k] + (params_.feature_upper[k] - params_.feature_lower[k]) * uniform01(rng_);
        } else {
          const double target = uniform01(rng_) * total;
          Eigen::Index pick = 0;
          double acc = 0.0;
          for (; pick < x.rows() - 1; ++pick) {
            acc += weight[pick];
            if (acc > target && weight[pick] > 0.0) break;
          }
          Eigen::Index jbest = 0;
          cur.resp.row(pick).maxCoeff(&jbest);
          const std::size_t jb = static_cast<std::size_t>(jbest);
          std::vector<int> o, mis;
          for (int k = 0; k < m; ++k) (isMissing(x(pick, k)) ? mis : o).push_back(k);
          mu = cur.mixture.means[jb];
          for (int k : o) mu[k] = x(pick, k);
          if (!mis.empty() && !o.empty()) {
            const Eigen::MatrixXd& r = cur.mixture.covariances[jb];
            const Eigen::VectorXd d = x.row(pick)(o).transpose() - cur.mixture.means[jb](o);
            const Eigen::VectorXd fill =
                cur.mixture.means[jb](mis) + r(mis, o) * Eigen::LLT<Eigen::MatrixXd>(r(o, o)).solve(d);
            for (std::size_t b = 0; b < mis.size(); ++b) mu[mis[b]] = fill[static_cast<Eigen::Index>(b)];
          }
        }
      }
      Mixture grown = cur.mixture;
      grown.weights.conservativeResize(n + 1);
      grown.weights.head(n) *= static_cast<double>(n) / (n + 1);
      grown.weights[n] = 1.0 / (n + 1);
      grown.means.push_back(mu);
      // R: section 3.3's identity. A mean drawn at an observation (PoorlyRepresented) gets the
      // identity in the whitened units of its parent, the state most responsible for it:
      // R = R_parent. The identity in the store's standardised units, diag(scale^2), is as wide
      // as the whole store, far wider than fitted states once a few outliers (windows straddling
      // two places) stretch the scale: in the pipeline's 3-place data a new state at place A's
      // centre had log N = -22 at A's observations against -4 for the state merging A and C, so
      // EM gave it only outliers, every trial was refused and A and C stayed merged. With its
      // parent's shape the new state is denser than the parent wherever the data are nearer mu,
      // so EM splits the parent. A mean between the states (Combination) or anywhere (Uniform)
      // has no parent it lies inside, and keeps the store-wide identity to reach observations.
      if (mode == NewStateInit::PoorlyRepresented && total_weight > 0.0) {
        Eigen::Index parent = 0;
        ExpectationMaximization::responsibilities(cur.mixture, mu).maxCoeff(&parent);
        grown.covariances.push_back(cur.mixture.covariances[static_cast<std::size_t>(parent)]);
      } else {
        grown.covariances.push_back(data.scale().array().square().matrix().asDiagonal());
      }
      Model trial = stabilise(grown);
      if (mode == NewStateInit::PoorlyRepresented && total_weight > 0.0) {
        // The parent's shape can also fail (a parent merging two places far apart along a
        // feature it is narrow in): try the store-wide identity too and keep the better model.
        grown.covariances.back() = data.scale().array().square().matrix().asDiagonal();
        Model wide = stabilise(grown);
        if (wide.bic < trial.bic) trial = std::move(wide);
      }
      window.push_back(trial.numStates());
      noteTrial(trial);
      if (trial.bic < cur.bic && lowEntropy(trial) < 0) {
        ++res.accepted_additions;
        accept(std::move(trial));
        continue;
      }
      ++res.rejected_additions;
    }
    if (!tried || settled()) {
      if (refineTau()) continue;
      res.stopped_by_oscillation = true;
      break;
    }
  }

  // Ids (state_matching.h): a new state keeps the id of the previous state whose stored
  // observations it took the majority of. What the previous states explained: for the rows
  // the previous re-fit used, its own responsibilities (still cached); for rows stored since
  // (all rows after setMap), the previous states' responsibilities now, counted only inside a
  // state's 99.9 % region, so that observations of a place the previous map lacked (novel ones)
  // are nobody's and cannot hand a state's id to the new place.
  StateMatch match;
  if (mixture_.numStates() > 0) {
    const int n_old = mixture_.numStates();
    const Eigen::Index rows = cur.resp.rows();
    Eigen::MatrixXd old_resp(rows, n_old);
    Eigen::Index cached = 0;
    if (store_resp_.cols() == n_old) {
      const std::size_t shift = evicted_ - store_resp_evicted_;
      if (shift < static_cast<std::size_t>(store_resp_.rows()))
        cached = std::min<Eigen::Index>(rows, store_resp_.rows() - static_cast<Eigen::Index>(shift));
      if (cached > 0) old_resp.topRows(cached) = store_resp_.middleRows(static_cast<Eigen::Index>(shift), cached);
    }
    if (cached < rows) {
      const Eigen::MatrixXd now = em.responsibilities(data, mixture_);
      const Eigen::MatrixXd tail = chiSquareTails(x, cached, mixture_);
      for (Eigen::Index i = cached; i < rows; ++i)
        for (int a = 0; a < n_old; ++a)
          old_resp(i, a) = tail(i - cached, a) >= kNoveltyTail ? now(i, a) : 0.0;
    }
    match = matchStates(old_resp, ids_, cur.resp, params_.lineage_min_fraction, &next_id_);
  } else {
    match = matchStates(Eigen::MatrixXd(), {}, cur.resp, params_.lineage_min_fraction, &next_id_);
  }
  const std::vector<std::uint32_t>& ids = match.ids;
  res.added_ids = match.added_ids;
  res.removed_ids = match.removed_ids;
  lineage_ = match.lineage;
  if (search) {
    if (effective) tau_ = tau;
    refits_since_search_ = 0;
    searched_version_ = store_version_;
    searched_mixture_ = cur.mixture;
    search_due_ = false;
  } else {
    ++refits_since_search_;
  }
  mixture_ = cur.mixture;
  mixture_covariance_type_ = params_.em.covariance_type;
  ids_ = ids;
  entropy_ = cur.entropy;
  observation_count_ = cur.resp.colwise().sum().transpose();
  store_resp_ = cur.resp;
  store_resp_version_ = store_version_;
  store_resp_evicted_ = evicted_;
  newest_stamp_used_ = stamps_.empty() ? 0.0 : stamps_[(head_ + store_size_ - 1) % store_size_];
  covariance_floors_ += res.covariance_floors;

  res.fitted = true;
  res.num_states = cur.numStates();
  res.bic = cur.bic;
  res.last_em = cur.em;
  res.report.observations_used = t;
  res.report.em_iterations = cur.em.iterations;
  res.report.log_likelihood = cur.em.log_likelihood;
  res.report.delta = cur.em.delta;
  res.report.converged = cur.em.converged;
  res.autocorrelation_time = tau;
  res.effective_observations = static_cast<double>(t) / tau;
  res.report.autocorrelation_time = res.autocorrelation_time;
  res.report.effective_observations = res.effective_observations;
  last_fit_ = res;
  return res;
}

std::string DynamicEm::setParams(const DynamicEmParams& params) {
  const std::string problem = params.validate();
  if (!problem.empty()) return problem;
  // Sizes first: Eigen's != sizes the comparison by one side (reads past the other's end).
  if (params.feature_lower.size() != params_.feature_lower.size())
    return "the number of features M cannot change at run time";
  if (params.feature_lower != params_.feature_lower || params.feature_upper != params_.feature_upper)
    return "the feature bounds cannot change at run time";
  if (params.store_capacity != params_.store_capacity) return "store_capacity cannot change at run time";
  if (params.seed != params_.seed) return "seed cannot change at run time";
  const bool mode_changed = params.entropy_mode != params_.entropy_mode;
  params_ = params;
  params_error_.clear();
  search_due_ = true;  // new thresholds may want another map
  // map() labels the entropies with the mode: they must be in it now, not after the next refit.
  if (mode_changed) refreshEntropy();
  return "";
}

void DynamicEm::refreshEntropy() {
  const int n = mixture_.numStates();
  if (n == 0) return;
  // The responsibilities the entropies (and observation counts) were computed from: the last
  // refit's, even when observations came since; after setMap, none yet: the store's now.
  Eigen::MatrixXd fresh;
  const Eigen::MatrixXd* w = &store_resp_;
  if (store_resp_.cols() != n) {
    if (store_size_ == 0) return;  // nothing to compute them from: the loaded map's stay
    fresh = storeResponsibilities();
    w = &fresh;
  }
  entropy_ = params_.entropy_mode == EntropyMode::Paper ? paperEntropy(*w) : normalizedEntropy(*w);
}

std::string DynamicEm::setMap(const TopoMap& map) {
  if (map.numFeatures() != dimension())
    return "the map has " + std::to_string(map.numFeatures()) + " features, the mapper " + std::to_string(dimension());
  if (map.states.empty()) return "the map has no states";
  const std::string problem = map.validate();
  if (!problem.empty()) return problem;
  for (const MapState& s : map.states)  // new states take ids above the largest: none above this
    if (s.id == std::numeric_limits<std::uint32_t>::max())
      return "state id " + std::to_string(s.id) + " leaves no id for the states the mapper adds";
  Mixture mixture;
  const int n = map.numStates();
  mixture.weights.resize(n);
  std::vector<std::uint32_t> ids;
  Eigen::VectorXd entropy(n), count(n);
  std::uint32_t largest = 0;
  for (int j = 0; j < n; ++j) {
    const MapState& s = map.states[static_cast<std::size_t>(j)];
    mixture.weights[j] = s.weight;
    mixture.means.push_back(s.mean);
    mixture.covariances.push_back(s.covariance);
    ids.push_back(s.id);
    entropy[j] = s.entropy;
    count[j] = s.observation_count;
    largest = std::max(largest, s.id);
  }
  mixture.weights /= mixture.weights.sum();
  // validate() accepted the type; the next refit() constrains the states to params()'s.
  CovarianceType type = CovarianceType::Full;
  parseCovarianceType(map.covariance_type, &type);
  mixture_ = std::move(mixture);
  mixture_covariance_type_ = type;
  ids_ = std::move(ids);
  next_id_ = std::max(next_id_, largest + 1);
  entropy_ = entropy;
  observation_count_ = count;
  last_fit_ = FitResult();
  last_fit_.report = map.report;
  newest_stamp_used_ = map.stamp;
  lineage_.clear();  // a loaded map did not come from the states it replaces
  search_due_ = true;
  // The cached store responsibilities belong to the replaced states.
  store_resp_.resize(0, 0);
  store_resp_version_ = store_version_ - 1;
  // map() labels the entropies with our mode: a map saved in the other one would show its
  // entropies under the wrong name until the next refit.
  if (map.entropy_mode != toString(params_.entropy_mode)) refreshEntropy();
  return "";
}

TopoMap DynamicEm::map() const {
  TopoMap out;
  out.feature_names = names_;
  out.feature_units = units_;
  out.entropy_mode = toString(params_.entropy_mode);
  out.covariance_type = toString(mixture_covariance_type_);
  out.report = last_fit_.report;
  out.stamp = newest_stamp_used_;
  for (int j = 0; j < mixture_.numStates(); ++j) {
    const std::size_t js = static_cast<std::size_t>(j);
    MapState s;
    s.id = ids_[js];
    s.weight = mixture_.weights[j];
    s.mean = mixture_.means[js];
    s.covariance = mixture_.covariances[js];
    s.observation_count = observation_count_.size() > j ? observation_count_[j] : 0.0;
    s.entropy = entropy_.size() > j ? entropy_[j] : 0.0;
    out.states.push_back(s);
  }
  out.lineage = lineage_;
  return out;
}

Eigen::MatrixXd DynamicEm::storeResponsibilities() const {
  if (mixture_.numStates() == 0) return Eigen::MatrixXd();
  if (store_resp_version_ == store_version_) return store_resp_;
  const EmData data(storeMatrix(), params_.feature_lower, params_.feature_upper);
  return ExpectationMaximization(params_.em).responsibilities(data, mixture_);
}

Eigen::VectorXd DynamicEm::responsibilities(const Eigen::VectorXd& observation) const {
  if (mixture_.numStates() == 0) return Eigen::VectorXd();
  if (observation.size() != dimension()) return ExpectationMaximization::responsibilities(mixture_, observation);
  std::size_t uncounted = 0;
  return ExpectationMaximization::responsibilities(mixture_, usableValues(observation, &uncounted, &uncounted, &uncounted));
}

}  // namespace core
}  // namespace topo_em

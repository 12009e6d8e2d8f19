// libFuzzer target: DynamicEm (paper sections 3.2-3.3) on small arbitrary observation
// matrices (t <= 200 rows, M <= 5 features) holding NaN (missing), +-Inf, +-1e300, 1e-300 and
// subnormals, with arbitrary parameters that pass DynamicEmParams::validate(), refitted one to
// three times (warm starts), with setParams() and setMap() in between.
//
// Asserted after every refit (abort() on violation): map().validate() is "", every mean,
// covariance, weight, observation count and entropy is finite, covariances are symmetric
// positive definite (LLT succeeds), weights sum to 1, the report and the BIC are finite, and the
// responsibilities of the store and of single observations are finite rows summing to 1.
//
// Iteration and step caps are kept small (max_iterations <= 40, max_outer_steps <= 8,
// max_states <= 8) so that one input costs milliseconds, not seconds: the defaults only make
// runs longer, not different in kind.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "fuzz_input.h"
#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/topo_map.h"

namespace topo_em {
namespace fuzz {
namespace {

constexpr int kMaxRows = 200;

core::DynamicEmParams makeParams(FuzzInput& in, int m) {
  core::DynamicEmParams p;
  p.feature_lower.resize(m);
  p.feature_upper.resize(m);
  for (int k = 0; k < m; ++k) {
    p.feature_lower[k] = in.number(-100.0, 100.0);
    p.feature_upper[k] = p.feature_lower[k] + in.number(1e-3, 1e3);
  }
  p.em.max_iterations = 1 + in.u8() % 40;
  p.em.stability_window = 1 + in.u8() % 4;
  p.em.delta_threshold = in.number(0.0, 0.05);
  if (in.flag()) {
    p.em.feature_resolution.resize(m);
    for (int k = 0; k < m; ++k) p.em.feature_resolution[k] = in.number(1e-9, 5.0);
  }
  p.em.resolution_fraction = in.number(1e-6, 0.1);
  p.em.min_state_mass = in.number(0.0, 1.0);
  p.em.use_complete_fast_path = in.flag();
  p.initial_states = 1 + in.u8() % 4;
  p.max_states = p.initial_states + in.u8() % 5;
  p.entropy_mode = in.flag() ? core::EntropyMode::Paper : core::EntropyMode::Normalized;
  p.entropy_threshold = p.entropy_mode == core::EntropyMode::Paper ? -in.number(0.0, 50.0) : in.number(-1.0, 6.0);
  p.new_state_init = static_cast<core::NewStateInit>(in.u8() % 3);
  p.penalty_factor = in.number(0.05, 8.0);
  p.oscillation_interval = 1 + in.u8() % 6;
  p.oscillation_threshold = in.u8() % 3;
  p.max_outer_steps = 1 + in.u8() % 8;
  p.lineage_min_fraction = in.number(0.0, 1.0);
  p.store_capacity = 2 + in.u16() % 250;
  p.min_observations = 1 + in.u8() % 20;
  p.seed = in.u64();
  return p;
}

// One observation row: usually a noisy copy of one of a few fuzzed place centres (so EM has
// structure to find), with a missing-feature mask; sometimes every value hostile.
Eigen::VectorXd makeRow(FuzzInput& in, const std::vector<Eigen::VectorXd>& centres, double spread) {
  const int m = static_cast<int>(centres.front().size());
  Eigen::VectorXd row(m);
  const std::uint8_t kind = in.u8();
  if (kind < 24) {
    for (int k = 0; k < m; ++k) row[k] = in.number(-1e3, 1e3);
    return row;
  }
  const Eigen::VectorXd& c = centres[kind % centres.size()];
  const std::uint8_t missing = kind >= 200 ? in.u8() : 0;
  for (int k = 0; k < m; ++k) {
    row[k] = (missing >> k) & 1 ? std::numeric_limits<double>::quiet_NaN()
                                : c[k] + spread * (static_cast<double>(in.u8()) - 127.5) / 127.5;
  }
  return row;
}

void checkRowStochastic(const Eigen::MatrixXd& r) {
  FUZZ_CHECK(r.allFinite());
  for (Eigen::Index i = 0; i < r.rows(); ++i) {
    FUZZ_CHECK((r.row(i).array() >= 0.0).all());
    FUZZ_CHECK(std::abs(r.row(i).sum() - 1.0) <= 1e-6);
  }
}

void checkMap(const core::DynamicEm& em, const core::FitResult& fit) {
  const core::TopoMap map = em.map();
  const std::string invalid = map.validate();
  if (!invalid.empty()) std::fprintf(stderr, "map.validate(): %s\n", invalid.c_str());
  FUZZ_CHECK(invalid.empty());
  FUZZ_CHECK(map.numFeatures() == em.dimension());
  double weights = 0.0;
  for (const core::MapState& s : map.states) {
    FUZZ_CHECK(s.mean.size() == em.dimension() && s.mean.allFinite());
    FUZZ_CHECK(s.covariance.rows() == em.dimension() && s.covariance.cols() == em.dimension());
    FUZZ_CHECK(s.covariance.allFinite());
    const double scale = s.covariance.cwiseAbs().maxCoeff();
    FUZZ_CHECK((s.covariance - s.covariance.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale);
    FUZZ_CHECK(Eigen::LLT<Eigen::MatrixXd>(s.covariance).info() == Eigen::Success);
    FUZZ_CHECK(finite(s.weight) && s.weight >= 0.0 && s.weight <= 1.0);
    FUZZ_CHECK(finite(s.observation_count) && s.observation_count >= 0.0);
    FUZZ_CHECK(finite(s.entropy));
    weights += s.weight;
  }
  if (!map.states.empty()) FUZZ_CHECK(std::abs(weights - 1.0) <= 1e-6);
  if (fit.fitted) {
    FUZZ_CHECK(fit.num_states == map.numStates() && fit.num_states >= 1);
    FUZZ_CHECK(fit.num_states <= em.params().max_states);
    FUZZ_CHECK(finite(fit.bic) && finite(fit.report.log_likelihood) && finite(fit.report.delta));
    FUZZ_CHECK(em.mixture().validate().empty());
    const Eigen::MatrixXd r = em.storeResponsibilities();
    FUZZ_CHECK(static_cast<std::size_t>(r.rows()) == em.storeSize() && r.cols() == map.numStates());
    checkRowStochastic(r);
  } else {
    FUZZ_CHECK(!fit.message.empty());
  }
}

}  // namespace
}  // namespace fuzz
}  // namespace topo_em

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace topo_em;
  using namespace topo_em::fuzz;
  FuzzInput in(data, size);
  const int m = 1 + in.u8() % 5;
  core::DynamicEmParams params = makeParams(in, m);
  const std::string invalid = params.validate();
  core::DynamicEm em(params);
  if (!invalid.empty()) {
    // Out-of-range fuzzed values (NaN bounds, ...): the object must refuse to fit, not crash.
    em.addObservation(Eigen::VectorXd::Zero(m), 0.0);
    const core::FitResult fit = em.refit();
    FUZZ_CHECK(!fit.fitted && em.map().states.empty());
    return 0;
  }

  std::vector<Eigen::VectorXd> centres(1 + in.u8() % 4, Eigen::VectorXd(m));
  for (Eigen::VectorXd& c : centres)
    for (int k = 0; k < m; ++k)
      c[k] = params.feature_lower[k] + (params.feature_upper[k] - params.feature_lower[k]) * (in.u8() / 255.0);
  const double spread = in.number(0.0, 10.0);

  double stamp = 0.0;
  const int rounds = 1 + in.u8() % 3;
  for (int round = 0; round < rounds && !in.empty(); ++round) {
    const int rows = in.u8() % (kMaxRows / rounds + 1);
    for (int i = 0; i < rows; ++i) {
      em.addObservation(makeRow(in, centres, spread), stamp);
      stamp += in.u8() < 250 ? 0.1 : in.number(-5.0, 5.0);
    }
    const core::FitResult fit = em.refit();
    checkMap(em, fit);
    if (fit.fitted) {
      const Eigen::VectorXd r = em.responsibilities(makeRow(in, centres, spread));
      FUZZ_CHECK(r.size() == em.map().numStates());
      checkRowStochastic(r.transpose());
    }
    switch (in.u8() % 4) {
      case 0: {  // thresholds tuned at run time
        core::DynamicEmParams p = em.params();
        p.entropy_threshold = p.entropy_mode == core::EntropyMode::Paper ? -in.number(0.0, 50.0) : in.number(-1.0, 6.0);
        p.penalty_factor = in.number(0.05, 8.0);
        p.max_states = p.initial_states + in.u8() % 5;
        const std::string refused = em.setParams(p);
        FUZZ_CHECK(refused.empty() == p.validate().empty());
        break;
      }
      case 1: {  // a saved map loaded back as the warm start
        const core::TopoMap map = em.map();
        if (!map.states.empty()) FUZZ_CHECK(em.setMap(map).empty());
        break;
      }
      default: break;
    }
  }
  return 0;
}

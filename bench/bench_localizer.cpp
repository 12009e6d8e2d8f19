// Cost of one HmmFilter::update() (the localizer's per-observation work) for maps of N = 4, 16
// and 64 states over M = 4 features, with complete observations and with one feature missing
// (the marginalising path of Gaussian::logPdf), plus Viterbi per observation row.
// Not a test: prints a table. Usage: bench_localizer [seconds per cell, default 0.3]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "topo_em/core/hmm.h"

namespace {

using topo_em::core::HmmFilter;
using topo_em::core::MapState;
using topo_em::core::TopoMap;

constexpr int kFeatures = 4;

TopoMap randomMap(int n, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  TopoMap map;
  for (int k = 0; k < kFeatures; ++k) map.feature_names.push_back("f" + std::to_string(k));
  for (int j = 0; j < n; ++j) {
    MapState s;
    s.id = static_cast<std::uint32_t>(j);
    s.weight = 1.0 / n;
    s.mean.resize(kFeatures);
    for (int k = 0; k < kFeatures; ++k) s.mean[k] = 3.0 * n01(*rng);
    Eigen::MatrixXd l(kFeatures, kFeatures);
    for (int r = 0; r < kFeatures; ++r)
      for (int c = 0; c < kFeatures; ++c) l(r, c) = 0.5 * n01(*rng);
    s.covariance = l * l.transpose() + 0.3 * Eigen::MatrixXd::Identity(kFeatures, kFeatures);
    s.covariance = 0.5 * (s.covariance + s.covariance.transpose()).eval();
    map.states.push_back(s);
  }
  map.transitions.resize(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) map.transitions(i, j) = u(*rng) + (i == j ? 5.0 : 0.0);
    map.transitions.row(i) /= map.transitions.row(i).sum();
  }
  return map;
}

Eigen::MatrixXd randomObservations(const TopoMap& map, int rows, bool one_missing, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, map.numStates() - 1);
  Eigen::MatrixXd obs(rows, kFeatures);
  for (int t = 0; t < rows; ++t) {
    const MapState& s = map.states[static_cast<std::size_t>(pick(*rng))];
    for (int k = 0; k < kFeatures; ++k) obs(t, k) = s.mean[k] + n01(*rng);
    if (one_missing) obs(t, t % kFeatures) = std::numeric_limits<double>::quiet_NaN();
  }
  return obs;
}

// Microseconds per filter update, repeating over `obs` for about `seconds`.
double usPerUpdate(const TopoMap& map, const Eigen::MatrixXd& obs, double seconds) {
  HmmFilter filter;
  if (!filter.setMap(map).empty()) return -1.0;
  std::vector<Eigen::VectorXd> rows;
  for (Eigen::Index t = 0; t < obs.rows(); ++t) rows.push_back(obs.row(t).transpose());
  double checksum = 0.0;
  for (const Eigen::VectorXd& o : rows) checksum += filter.update(o).best_probability;  // warm-up
  const auto start = std::chrono::steady_clock::now();
  std::size_t updates = 0;
  double elapsed = 0.0;
  do {
    for (const Eigen::VectorXd& o : rows) checksum += filter.update(o).best_probability;
    updates += rows.size();
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  } while (elapsed < seconds);
  if (!(checksum > 0.0)) std::fprintf(stderr, "unexpected checksum %g\n", checksum);
  return 1e6 * elapsed / static_cast<double>(updates);
}

double usPerViterbiRow(const TopoMap& map, const Eigen::MatrixXd& obs, double seconds) {
  const auto start = std::chrono::steady_clock::now();
  std::size_t rows = 0;
  double elapsed = 0.0;
  do {
    const topo_em::core::ViterbiResult r = topo_em::core::viterbi(map, obs);
    if (!r.error.empty()) return -1.0;
    rows += r.path.size();
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  } while (elapsed < seconds);
  return 1e6 * elapsed / static_cast<double>(rows);
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 0.3;
  if (!(seconds > 0.0)) {
    std::fprintf(stderr, "usage: %s [seconds per cell > 0]\n", argv[0]);
    return 2;
  }
  std::printf("HmmFilter::update and viterbi, M = %d features, %.2f s per cell\n", kFeatures, seconds);
  std::printf("%6s | %18s | %20s | %16s\n", "N", "update us (full)", "update us (1 miss)", "viterbi us/row");
  std::printf("-------+--------------------+----------------------+-----------------\n");
  std::mt19937_64 rng(2024);
  for (int n : {4, 16, 64}) {
    const TopoMap map = randomMap(n, &rng);
    const Eigen::MatrixXd full = randomObservations(map, 1000, false, &rng);
    const Eigen::MatrixXd missing = randomObservations(map, 1000, true, &rng);
    std::printf("%6d | %18.3f | %20.3f | %16.3f\n", n, usPerUpdate(map, full, seconds),
                usPerUpdate(map, missing, seconds), usPerViterbiRow(map, full, seconds));
  }
  return 0;
}

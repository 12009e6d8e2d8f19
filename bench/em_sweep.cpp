// The 420-case EM sweep: seeded data sets and starts, every one fitted by
// ExpectationMaximization::fit with the library it is linked against, results printed one case
// per line (iterations, converged, delta, log-likelihood, weights, means, covariances, and
// EmData's centre and scale, all with 17 digits). bench/run_em_sweep.sh builds it against two versions of src/core (or runs it with
// each kernel) and compares the lines: same iteration counts and convergence, parameters equal
// to 1e-12 relative. Uses only the public API of em.h, so any version of the core builds it.
//
// Cases: M = 1..7 features x N = 1, 2, 3, 5, 8 states x missing fraction 0, 0.1, 0.35 x 4
// seeds = 420. t = 150 .. 4,000 rows (not multiples of 256: every block edge is crossed),
// places at random means with random full covariances, visited in dwells; the start is the
// true means displaced, unit covariances, uniform weights; the default stopping rule (delta <
// 1e-3 t, L = 3, cap 200), so iteration counts are the stopping rule's, not a fixed number.
//
// Usage: em_sweep [--cases A:B] [--row-order K]   (default all, 0:420; K = 0)
// --row-order K > 0 fits the same rows in another order: row i of the data goes to position
// (i * p) mod t, p the K-th prime not dividing t (a fixed permutation). The mathematics is the
// same (EM does not depend on the order of the observations); only the order of the additions
// changes, so the differences it makes are the rounding spread of the build it runs, its own
// noise floor for each case (bench/run_em_sweep.sh).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "topo_em/core/em.h"

using topo_em::core::EmData;
using topo_em::core::EmParams;
using topo_em::core::EmResult;
using topo_em::core::ExpectationMaximization;
using topo_em::core::Mixture;

namespace {

constexpr int kDims[] = {1, 2, 3, 4, 5, 6, 7};
constexpr int kStates[] = {1, 2, 3, 5, 8};
constexpr double kMissing[] = {0.0, 0.1, 0.35};
constexpr int kSeeds = 4;
constexpr int kCases = 7 * 5 * 3 * kSeeds;

void printCase(int id, int m, int n, double missing, int seed, const EmResult& r, const EmData& data) {
  std::printf("case %d m %d n %d missing %.2f seed %d it %d conv %d delta %.17g ll %.17g w", id, m, n, missing, seed,
              r.report.iterations, r.report.converged ? 1 : 0, r.report.delta, r.report.log_likelihood);
  const Mixture& x = r.mixture;
  for (int j = 0; j < x.numStates(); ++j) std::printf(" %.17g", x.weights[j]);
  std::printf(" mu");
  for (const Eigen::VectorXd& mu : x.means)
    for (Eigen::Index k = 0; k < mu.size(); ++k) std::printf(" %.17g", mu[k]);
  std::printf(" R");
  for (const Eigen::MatrixXd& c : x.covariances)
    for (Eigen::Index a = 0; a < c.rows(); ++a)
      for (Eigen::Index b = 0; b <= a; ++b) std::printf(" %.17g", c(a, b));
  // EmData's standardisation (EM computes in (x - centre) / scale): the units of its arithmetic.
  std::printf(" centre");
  for (Eigen::Index k = 0; k < data.center().size(); ++k) std::printf(" %.17g", data.center()[k]);
  std::printf(" scale");
  for (Eigen::Index k = 0; k < data.scale().size(); ++k) std::printf(" %.17g", data.scale()[k]);
  std::printf("\n");
}

int row_order = 0;

// The permutation of --row-order: i -> (i * p) mod t.
Eigen::MatrixXd reordered(const Eigen::MatrixXd& x, int k) {
  const long t = x.rows();
  long p = 1;
  for (long c = 2, found = 0; found < k; ++c) {
    bool prime = true;
    for (long d = 2; d * d <= c; ++d) prime = prime && c % d != 0;
    if (prime && t % c != 0) p = c, ++found;
  }
  Eigen::MatrixXd out(x.rows(), x.cols());
  for (long i = 0; i < t; ++i) out.row((i * p) % t) = x.row(i);
  return out;
}

void runCase(int id) {
  int rest = id;
  const int seed = rest % kSeeds;
  rest /= kSeeds;
  const double missing = kMissing[rest % 3];
  rest /= 3;
  const int n = kStates[rest % 5];
  rest /= 5;
  const int m = kDims[rest % 7];
  std::mt19937_64 rng(1000003ULL * static_cast<unsigned long long>(id) + 17);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int t = 150 + static_cast<int>(u(rng) * 3850);
  // Places: means in [0, 10]^m, covariances A A^T / m + 0.05 I scaled per place.
  const int places = n + (seed % 2);  // one place more than states on odd seeds
  std::vector<Eigen::VectorXd> mu;
  std::vector<Eigen::MatrixXd> chol;
  for (int j = 0; j < places; ++j) {
    Eigen::VectorXd c(m);
    for (int k = 0; k < m; ++k) c[k] = 10.0 * u(rng);
    Eigen::MatrixXd a(m, m);
    for (int r = 0; r < m; ++r)
      for (int q = 0; q < m; ++q) a(r, q) = g(rng);
    const double s = 0.05 + 0.6 * u(rng);
    const Eigen::MatrixXd cov = s * (a * a.transpose() / m + 0.05 * Eigen::MatrixXd::Identity(m, m));
    mu.push_back(c);
    chol.push_back(cov.llt().matrixL());
  }
  Eigen::MatrixXd x(t, m);
  const int dwell = 20 + static_cast<int>(u(rng) * 60);
  for (int i = 0; i < t; ++i) {
    const int j = (i / dwell) % places;
    Eigen::VectorXd z(m);
    for (int k = 0; k < m; ++k) z[k] = g(rng);
    x.row(i) = (mu[static_cast<std::size_t>(j)] + chol[static_cast<std::size_t>(j)] * z).transpose();
    // Missing completely at random, but never the whole row.
    if (missing > 0.0 && m > 1)
      for (int k = 0; k < m; ++k)
        if (u(rng) < missing && k != i % m) x(i, k) = std::numeric_limits<double>::quiet_NaN();
  }
  Mixture init;
  init.weights = Eigen::VectorXd::Constant(n, 1.0 / n);
  for (int j = 0; j < n; ++j) {
    Eigen::VectorXd c = mu[static_cast<std::size_t>(j % places)];
    for (int k = 0; k < m; ++k) c[k] += 0.8 * g(rng);
    init.means.push_back(c);
    init.covariances.push_back(Eigen::MatrixXd::Identity(m, m));
  }
  EmParams p;
  p.max_iterations = 200;
  const EmData data(row_order > 0 ? reordered(x, row_order) : x);
  const EmResult r = ExpectationMaximization(p).fit(data, init);
  printCase(id, m, n, missing, seed, r, data);
}

}  // namespace

int main(int argc, char** argv) {
  int first = 0, last = kCases;
  for (int a = 1; a + 1 < argc; ++a) {
    if (std::string(argv[a]) == "--cases" && std::sscanf(argv[a + 1], "%d:%d", &first, &last) == 2) ++a;
    else if (std::string(argv[a]) == "--row-order") row_order = std::atoi(argv[++a]);
  }
  for (int id = first; id < last && id < kCases; ++id) runCase(id);
  return 0;
}

// Benchmark of one EM iteration (t = 100,000 observations, M = 4, N = 8, full covariance, one
// core) against OpenCV's cv::ml::EM (here) and scikit-learn's GaussianMixture
// (bench_em_peers.py, run from here), on the same data with the same initial parameters and a
// fixed iteration count; plus the arithmetic lower bound and a full dynamic EM run against a
// scikit-learn BIC sweep over N = 1..12. Not a test: it prints one table.
//
// Usage: bench_em --peers bench/bench_em_peers.py --dir /tmp/topo_em_bench [--iterations 20]
//        [--native "MS GFLOPS MEXP_PER_S KERNEL"]   (figures of an -march=native build, shown too)
//        [--native-flags FLAGS]                     (what that build was compiled with, for its label:
//                                              -march=native, or -mavx2,-mfma for an AVX2 bound)
//        [--kernel scalar|sse2|avx2|avx2_zen|avx512] (force EM's kernels; default: the load-time choice,
//                                              which TOPO_EM_EM_KERNEL also forces)
//        bench_em --ours-only [--iterations 20]     (prints those figures and exits)
// bench/run_em_bench.sh builds both (-O3, and -O3 -march=native, or -O3 -mavx2 -mfma when an
// AVX2 kernel is forced) and runs them.
//
// Times are CPU time of the process (CLOCK_PROCESS_CPUTIME_ID; Python: time.process_time), with
// every peer on one thread: on a machine shared with other jobs, wall time measures the other
// jobs too. Wall times are printed beside them. Each figure is the best of 3-5 runs.
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/ml.hpp>

#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/em.h"
#include "topo_em/core/em_kernels.h"
#include "topo_em/core/gaussian.h"

using topo_em::core::DynamicEm;
using topo_em::core::DynamicEmParams;
using topo_em::core::EmData;
using topo_em::core::EmParams;
using topo_em::core::EmResult;
using topo_em::core::ExpectationMaximization;
using topo_em::core::FitResult;
using topo_em::core::Mixture;

namespace {

constexpr int kT = 100000, kM = 4, kN = 8;

double nowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

// Best CPU and wall time [ms] of `runs` calls of f.
template <class F>
std::pair<double, double> best(int runs, F f) {
  double cpu = 1e300, wall = 1e300;
  for (int r = 0; r < runs; ++r) {
    const double c0 = cpuMs(), w0 = nowMs();
    f();
    cpu = std::min(cpu, cpuMs() - c0);
    wall = std::min(wall, nowMs() - w0);
  }
  return {cpu, wall};
}

// 8 places in 4-D with random full covariances, visited in dwells of 50 observations.
void makeData(Eigen::MatrixXd* x, Mixture* truth, Mixture* init) {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.0, 10.0);
  truth->weights = Eigen::VectorXd::Constant(kN, 1.0 / kN);
  for (int j = 0; j < kN; ++j) {
    Eigen::VectorXd mu(kM);
    for (int k = 0; k < kM; ++k) mu[k] = u(rng);
    Eigen::MatrixXd a(kM, kM);
    for (int r = 0; r < kM; ++r)
      for (int c = 0; c < kM; ++c) a(r, c) = g(rng);
    truth->means.push_back(mu);
    truth->covariances.push_back(0.15 * (a * a.transpose() / kM + 0.2 * Eigen::MatrixXd::Identity(kM, kM)));
  }
  x->resize(kT, kM);
  for (int i = 0; i < kT; ++i) {
    const int j = (i / 50 + (i / 400)) % kN;
    const Eigen::MatrixXd l = truth->covariances[static_cast<std::size_t>(j)].llt().matrixL();
    Eigen::VectorXd z(kM);
    for (int k = 0; k < kM; ++k) z[k] = g(rng);
    x->row(i) = (truth->means[static_cast<std::size_t>(j)] + l * z).transpose();
  }
  // The common start: true means displaced by N(0, 0.7^2), unit covariances, equal weights.
  init->weights = Eigen::VectorXd::Constant(kN, 1.0 / kN);
  for (int j = 0; j < kN; ++j) {
    Eigen::VectorXd mu = truth->means[static_cast<std::size_t>(j)];
    for (int k = 0; k < kM; ++k) mu[k] += 0.7 * g(rng);
    init->means.push_back(mu);
    init->covariances.push_back(Eigen::MatrixXd::Identity(kM, kM));
  }
}

void writeFiles(const std::string& dir, const Eigen::MatrixXd& x, const Mixture& init) {
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> xr = x;
  std::ofstream bin(dir + "/data.bin", std::ios::binary);
  bin.write(reinterpret_cast<const char*>(xr.data()), static_cast<std::streamsize>(sizeof(double) * xr.size()));
  std::ofstream txt(dir + "/init.txt");
  txt.precision(17);
  txt << kN << " " << kM << "\n";
  for (int j = 0; j < kN; ++j) {
    const auto js = static_cast<std::size_t>(j);
    txt << init.weights[j];
    for (int k = 0; k < kM; ++k) txt << " " << init.means[js][k];
    for (int r = 0; r < kM; ++r)
      for (int c = 0; c < kM; ++c) txt << " " << init.covariances[js](r, c);
    txt << "\n";
  }
}

// Double-precision GEMM rate of this build on this core [FLOP/s]: best of 5 products of
// 768 x 768 matrices (2 n^3 flops each), the peak a dense kernel reaches here.
double gemmRate() {
  const int n = 768;
  const Eigen::MatrixXd a = Eigen::MatrixXd::Random(n, n), b = Eigen::MatrixXd::Random(n, n);
  Eigen::MatrixXd c(n, n);
  const double ms = best(5, [&] { c.noalias() = a * b; }).first;
  if (!std::isfinite(c.sum())) std::cerr << "gemm produced non-finite values\n";
  return 2.0 * n * n * static_cast<double>(n) / (ms * 1e-3);
}

// exp rate of this build [exp/s]: best of 5 over 256 passes of 4096 arguments in [-30, 0], the
// faster of Eigen's vectorised exp and the running kernel's (em_kernels.h: what the E-step uses). The
// arrays (2 x 32 KB) stay in cache, as the E-step's blocks do: the rate of the arithmetic, not
// of memory (one pass over 8 MB arrays, as this measured before, ran 15-25 % slower here).
double expRate() {
  const int n = 4096, passes = 256;
  const Eigen::ArrayXd a = -15.0 * (Eigen::ArrayXd::Random(n) + 1.0);
  Eigen::ArrayXd b(n), c(n);
  // The empty asm with a memory clobber keeps the compiler from merging identical passes.
  const double eigen_ms = best(5, [&] {
    for (int p = 0; p < passes; ++p) {
      b = a.exp();
      asm volatile("" : : "r"(b.data()) : "memory");
    }
  }).first;
  const double ours_ms = best(5, [&] {
    for (int p = 0; p < passes; ++p) topo_em::core::em_kernels::kernels().exp_non_positive(a.data(), c.data(), n);
  }).first;
  if (!std::isfinite(b.sum()) || (b - c).abs().maxCoeff() > 1e-15) std::cerr << "exp implementations disagree\n";
  return static_cast<double>(n) * passes / (std::min(eigen_ms, ours_ms) * 1e-3);
}

std::map<std::string, std::string> runPeers(const std::string& script, const std::string& dir, int iterations) {
  std::map<std::string, std::string> kv;
  const std::string cmd = "OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 /usr/bin/python3 '" + script +
                          "' '" + dir + "' " + std::to_string(iterations);
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return kv;
  char line[4096];
  while (std::fgets(line, sizeof(line), p)) {
    std::string s(line);
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
    const auto eq = s.find('=');
    if (eq != std::string::npos) kv[s.substr(0, eq)] = s.substr(eq + 1);
  }
  const int rc = pclose(p);
  if (rc != 0) std::cerr << "peer script exited with " << rc << "\n";
  return kv;
}

}  // namespace

// Arithmetic lower bound of one iteration (E-step + M-step): per observation i and state j,
// the operations of the cheapest dense formulation (every w_ij computed),
// E: d = o - mu (M), z = L^-1 d (M(M+1)/2 mul + M(M-1)/2 add), |z|^2 (M mul + M-1 add),
//    log-density (2), log-sum-exp (max, subtract, sum, scale: 4; one division per observation:
//    1/N) and one exp;
// M: sufficient statistics as raw moments (R = S2 / n - mu mu^T afterwards, O(N M^2) per
//    iteration, not counted): sum w (1), w o (M), sum w o (M), sum (w o) o^T lower triangle
//    (M(M+1)). (A centred scatter, sum w d d^T with d = o - mu, needs M more per pair. This
//    bound counted that and 2M for |z|^2, and not the division, before: 67 flops a pair, now 62.)
// Not counted: delta (11)-(12), which topo_em computes every iteration and the peers do not
// (the stopping rule, an L t N float ring streamed from memory).
// Flops run at the GEMM rate, exps at the in-cache exp rate; the machine bound takes the best
// rates of the -O3 and -march=native builds.
struct Bound {
  double flops, exps, gemm, exp_rate;
  double ms() const { return 1e3 * (flops / gemm + exps / exp_rate); }
};

Bound bound() {
  const double e_step = kM + kM * (kM + 1) / 2.0 + kM * (kM - 1) / 2.0 + (2.0 * kM - 1.0) + 2.0 + 4.0 + 1.0 / kN;
  const double m_step = 1.0 + 2.0 * kM + kM * (kM + 1.0);
  return {(e_step + m_step) * kT * kN, static_cast<double>(kT) * kN, gemmRate(), expRate()};
}

int main(int argc, char** argv) {
  std::string peers = "bench/bench_em_peers.py", dir = "/tmp/topo_em_bench", native, kernel;
  std::string native_flags = "-march=native";
  int iterations = 20;
  bool ours_only = false;
  for (int a = 1; a < argc; ++a) {
    const std::string k = argv[a];
    const std::string v = a + 1 < argc ? argv[a + 1] : "";
    if (k == "--ours-only") ours_only = true;
    else if (k == "--peers") peers = v, ++a;
    else if (k == "--dir") dir = v, ++a;
    else if (k == "--native") native = v, ++a;
    else if (k == "--iterations") iterations = std::max(2, std::stoi(v)), ++a;
    else if (k == "--kernel") kernel = v, ++a;
    else if (k == "--native-flags") native_flags = v, ++a;
  }
  // The E-/M-step kernels: the load-time choice (TOPO_EM_EM_KERNEL forces one), or --kernel.
  if (!kernel.empty() && !topo_em::core::em_kernels::setKernels(kernel)) {
    std::cerr << "bench_em: kernel '" << kernel << "' not available here\n";
    return 2;
  }
  const std::string kernel_name = topo_em::core::em_kernels::kernelName();
  cv::setNumThreads(1);

  Eigen::MatrixXd x;
  Mixture truth, init;
  makeData(&x, &truth, &init);

  // --- topo_em, fixed iteration count (delta_threshold 0 never stops early).
  EmParams p;
  p.max_iterations = iterations;
  p.delta_threshold = 0.0;
  const ExpectationMaximization em(p);
  const EmData data(x);
  EmResult ours;
  const auto ours_t = best(5, [&] { ours = em.fit(data, init); });
  const double ours_ms = ours_t.first / iterations;
  const Bound b = bound();
  if (ours_only) {
    std::printf("%.3f %.3f %.1f %s\n", ours_ms, b.gemm * 1e-9, b.exp_rate * 1e-6, kernel_name.c_str());
    return 0;
  }
  writeFiles(dir, x, init);

  // --- OpenCV cv::ml::EM, COV_MAT_GENERIC, from the same means, covariances and weights.
  cv::Mat samples(kT, kM, CV_64F), means0(kN, kM, CV_64F), weights0(1, kN, CV_64F);
  for (int i = 0; i < kT; ++i)
    for (int k = 0; k < kM; ++k) samples.at<double>(i, k) = x(i, k);
  std::vector<cv::Mat> covs0;
  for (int j = 0; j < kN; ++j) {
    const auto js = static_cast<std::size_t>(j);
    weights0.at<double>(0, j) = init.weights[j];
    cv::Mat c(kM, kM, CV_64F);
    for (int k = 0; k < kM; ++k) {
      means0.at<double>(j, k) = init.means[js][k];
      for (int l = 0; l < kM; ++l) c.at<double>(k, l) = init.covariances[js](k, l);
    }
    covs0.push_back(c);
  }
  double cv_loglik = 0.0;
  const auto cv_t = best(3, [&] {
    cv::Ptr<cv::ml::EM> model = cv::ml::EM::create();
    model->setClustersNumber(kN);
    model->setCovarianceMatrixType(cv::ml::EM::COV_MAT_GENERIC);
    model->setTermCriteria(cv::TermCriteria(cv::TermCriteria::COUNT, iterations, 0.0));
    cv::Mat loglik;
    model->trainE(samples, means0, covs0, weights0, loglik);
    cv_loglik = cv::sum(loglik)[0];
  });
  const double cv_ms = cv_t.first / iterations;

  // --- Full dynamic EM (N chosen automatically) on the same data, whole data in the store.
  DynamicEmParams dp;
  dp.feature_lower = Eigen::VectorXd::Constant(kM, -10.0);
  dp.feature_upper = Eigen::VectorXd::Constant(kM, 20.0);
  dp.store_capacity = kT;
  DynamicEm dyn(dp);
  for (int i = 0; i < kT; ++i) dyn.addObservation(x.row(i).transpose(), 0.1 * i);
  FitResult fr;
  const auto dyn_t = best(1, [&] { fr = dyn.refit(); });

  // --- scikit-learn (separate process, one thread, verified by threadpoolctl).
  const auto sk = runPeers(peers, dir, iterations);
  auto get = [&](const char* key) { return sk.count(key) ? sk.at(key) : std::string("n/a"); };
  auto num = [&](const char* key) { return sk.count(key) ? std::stod(sk.at(key)) : NAN; };
  const double sk_ms = num("sklearn_cpu_ms_per_iteration");

  std::printf("\nEM benchmark: t=%d M=%d N=%d full covariance, %d iterations from the same start, one thread each\n",
              kT, kM, kN, iterations);
  std::string available;
  for (const std::string& k : topo_em::core::em_kernels::availableKernels()) available += " " + k;
  std::printf("kernel that ran: %s (this CPU runs:%s; TOPO_EM_EM_KERNEL or --kernel forces one)\n", kernel_name.c_str(),
              available.c_str());
  std::printf("%-46s %10s %10s %9s  %s\n", "implementation", "cpu ms/it", "wall ms/it", "ratio", "mean log-lik [nats/obs]");
  std::printf("%-46s %10.3f %10.3f %9s  %.9f\n", ("topo_em ExpectationMaximization (-O3, " + kernel_name + ")").c_str(),
              ours_ms, ours_t.second / iterations, "1.00x", ours.report.log_likelihood / kT);
  double native_ms = NAN, native_gemm = NAN, native_exp = NAN;
  char native_kernel[32] = "?";
  if (!native.empty() &&
      std::sscanf(native.c_str(), "%lf %lf %lf %31s", &native_ms, &native_gemm, &native_exp, native_kernel) >= 3)
    std::printf("%-46s %10.3f %10s %8.2fx\n",
                ("topo_em ExpectationMaximization (" + native_flags + ", " + std::string(native_kernel) + ")").c_str(),
                native_ms, "", native_ms / ours_ms);
  std::printf("%-46s %10.3f %10.3f %8.2fx  %.9f\n", "OpenCV 4.6 cv::ml::EM (COV_MAT_GENERIC)", cv_ms,
              cv_t.second / iterations, cv_ms / ours_ms, cv_loglik / kT);
  std::printf("%-46s %10.3f %10.3f %8.2fx  %s\n", ("scikit-learn " + get("sklearn_version") + " GaussianMixture").c_str(),
              sk_ms, num("sklearn_wall_ms_per_iteration"), sk_ms / ours_ms, get("sklearn_mean_loglik").c_str());
  // The bound at this machine's speed: the best GEMM and exp rates either build reached.
  Bound machine = b;
  if (std::isfinite(native_gemm)) {
    machine.gemm = std::max(b.gemm, native_gemm * 1e9);
    machine.exp_rate = std::max(b.exp_rate, native_exp * 1e6);
  }
  std::printf("%-46s %10.3f %10s %8.2fx  (%.1f MFLOP + %.2f M exp per iteration)\n",
              "arithmetic lower bound (this machine)", machine.ms(), "", machine.ms() / ours_ms, machine.flops * 1e-6,
              machine.exps * 1e-6);
  std::printf("  one core: GEMM %.2f GFLOP/s, exp %.0f M/s (-O3 build: %.2f GFLOP/s, %.0f M/s); sklearn BLAS threads: %s\n",
              machine.gemm * 1e-9, machine.exp_rate * 1e-6, b.gemm * 1e-9, b.exp_rate * 1e-6,
              get("sklearn_threads").c_str());
  // The ratios with what they were measured against: the kernel and this machine's rates.
  std::printf("  -O3 [%s kernel]: topo_em/bound %.2f (target <= 1.5), sklearn/topo_em %.1f (>= 25), opencv/topo_em %.1f "
              "(>= 2); bound at GEMM %.1f GFLOP/s, exp %.0f M/s\n",
              kernel_name.c_str(), ours_ms / machine.ms(), sk_ms / ours_ms, cv_ms / ours_ms, machine.gemm * 1e-9,
              machine.exp_rate * 1e-6);
  if (std::isfinite(native_ms))
    std::printf("  %s [%s kernel]: topo_em/bound %.2f, sklearn/topo_em %.1f, opencv/topo_em %.1f\n",
                native_flags.c_str(), native_kernel, native_ms / machine.ms(), sk_ms / native_ms, cv_ms / native_ms);
  std::printf("%-46s %10s %10s %9s\n", "choosing N (same data)", "cpu s", "wall s", "N");
  std::printf("%-46s %10.2f %10.2f %9d  (%d stabilisations)\n", "topo_em DynamicEm::refit (N0 = 1, -O3)",
              dyn_t.first * 1e-3, dyn_t.second * 1e-3, fr.num_states, fr.outer_steps);
  std::printf("%-46s %10s %10s %9s  (12 fits, k-means init, default tol)\n", "scikit-learn BIC sweep N = 1..12",
              get("sklearn_bic_sweep_cpu_s").c_str(), get("sklearn_bic_sweep_wall_s").c_str(),
              get("sklearn_bic_best_n").c_str());
  std::printf("em_ms_per_iteration topo_em=%.3f sklearn=%.3f opencv=%.3f kernel=%s gemm_gflops=%.2f exp_mps=%.0f\n",
              ours_ms, sk_ms, cv_ms, kernel_name.c_str(), machine.gemm * 1e-9, machine.exp_rate * 1e-6);
  // Every raw figure of this round, for run_em_bench.sh's best-of-rounds summary.
  std::printf("em_round o3_ms=%.4f native_ms=%.4f sklearn_ms=%.4f opencv_ms=%.4f o3_gemm_gflops=%.3f o3_exp_mps=%.1f "
              "native_gemm_gflops=%.3f native_exp_mps=%.1f mflop=%.3f mexp=%.4f kernel=%s native_kernel=%s "
              "native_flags=%s\n",
              ours_ms, native_ms, sk_ms, cv_ms, b.gemm * 1e-9, b.exp_rate * 1e-6, native_gemm, native_exp,
              machine.flops * 1e-6, machine.exps * 1e-6, kernel_name.c_str(), native_kernel, native_flags.c_str());
  return 0;
}

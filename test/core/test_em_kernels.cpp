// EM's per-block kernels (em_kernels.h): the load-time choice, forcing one, and every kernel this
// CPU runs against the scalar reference, kernel by kernel and through whole EM fits.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "topo_em/core/em.h"
#include "topo_em/core/em_kernels.h"

namespace topo_em {
namespace core {
namespace {

namespace ek = em_kernels;

// Restores the load-time kernels when a test that switched them ends.
struct KernelGuard {
  ~KernelGuard() { ek::setKernels(""); }
};

bool hasKernel(const std::string& name) {
  for (const std::string& k : ek::availableKernels())
    if (k == name) return true;
  return false;
}

// The weighted raw moments of nb rows (feature k of row i at x[k ld + i]), summed row by row:
// column j = sum_i weight(i, j) z_i, z = [1, x, the products x_k x_l (l <= k) row by row].
template <typename Weight>
Eigen::MatrixXd directMoments(const std::vector<double>& x, int ld, int m, int nb, int n, Weight weight) {
  const int kz = 1 + m + m * (m + 1) / 2;
  Eigen::MatrixXd mom = Eigen::MatrixXd::Zero(kz, n);
  for (int i = 0; i < nb; ++i) {
    Eigen::VectorXd z(kz);
    z[0] = 1.0;
    int c = 1 + m;
    for (int k = 0; k < m; ++k) {
      z[1 + k] = x[static_cast<std::size_t>(k * ld + i)];
      for (int q = 0; q <= k; ++q) z[c++] = x[static_cast<std::size_t>(k * ld + i)] * x[static_cast<std::size_t>(q * ld + i)];
    }
    for (int j = 0; j < n; ++j) mom.col(j) += weight(i, j) * z;
  }
  return mom;
}

double normwise(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(a.cwiseAbs().maxCoeff(), 1e-300);
}

TEST(EmKernels, DispatcherPicksTheBestTheCpuRuns) {
#if defined(__x86_64__) && defined(__GNUC__)
  ek::CpuFeatures avx2;
  avx2.sse2 = avx2.avx2_fma = true;
  EXPECT_EQ(ek::chooseKernel(avx2, nullptr), "avx2");  // AVX2 + FMA, no AVX-512: this machine
  EXPECT_EQ(ek::chooseKernel(avx2, ""), "avx2");
  EXPECT_EQ(ek::chooseKernel(avx2, "auto"), "avx2");
  ek::CpuFeatures zen = avx2;  // an AMD AVX2 core (Zen 1-3): the same instructions, Zen's tuning
  zen.amd = true;
  EXPECT_EQ(ek::chooseKernel(zen, nullptr), "avx2_zen");
  EXPECT_EQ(ek::chooseKernel(zen, "avx2"), "avx2");
  EXPECT_EQ(ek::chooseKernel(avx2, "avx2_zen"), "avx2");  // only on AMD
  ek::CpuFeatures avx512 = avx2;
  avx512.avx512f = true;
  EXPECT_EQ(ek::chooseKernel(avx512, nullptr), "avx512");
  ek::CpuFeatures zen4 = avx512;  // AMD with AVX-512 (Zen 4): the wider kernel
  zen4.amd = true;
  EXPECT_EQ(ek::chooseKernel(zen4, nullptr), "avx512");
  ek::CpuFeatures amd_sse2;  // an AMD CPU without AVX2 runs the sse2 kernels
  amd_sse2.sse2 = amd_sse2.amd = true;
  EXPECT_EQ(ek::chooseKernel(amd_sse2, nullptr), "sse2");
  ek::CpuFeatures no_fma;  // AVX2 without FMA does not run the avx2 kernels
  no_fma.sse2 = true;
  EXPECT_EQ(ek::chooseKernel(no_fma, nullptr), "sse2");
  EXPECT_EQ(ek::chooseKernel(ek::CpuFeatures(), nullptr), "scalar");
  // Forcing: any kernel the CPU runs; one it cannot run, or an unknown name, is refused with
  // the reason and the best is used.
  std::string problem;
  EXPECT_EQ(ek::chooseKernel(avx512, "avx2", &problem), "avx2");
  EXPECT_EQ(problem, "");
  EXPECT_EQ(ek::chooseKernel(avx2, "sse2", &problem), "sse2");
  EXPECT_EQ(ek::chooseKernel(avx2, "scalar", &problem), "scalar");
  EXPECT_EQ(ek::chooseKernel(avx2, "avx512", &problem), "avx2");
  EXPECT_EQ(problem, "TOPO_EM_EM_KERNEL=avx512: this CPU cannot run it; using avx2");
  EXPECT_EQ(ek::chooseKernel(avx2, "neon", &problem), "avx2");
  EXPECT_NE(problem.find("no such kernel"), std::string::npos) << problem;
#else
  EXPECT_EQ(ek::chooseKernel(ek::CpuFeatures(), nullptr), "scalar");
#endif
}

TEST(EmKernels, ThisCpuGetsItsKernelAtLoad) {
  const ek::CpuFeatures cpu = ek::cpuFeatures();
  const char* forced = std::getenv("TOPO_EM_EM_KERNEL");
  const std::string expected = ek::chooseKernel(cpu, forced);
  EXPECT_EQ(ek::kernelName(), expected);
  std::cout << "[ kernel   ] " << ek::kernelName() << " (TOPO_EM_EM_KERNEL " << (forced ? forced : "unset")
            << "; CPU: avx2+fma " << cpu.avx2_fma << ", avx512f " << cpu.avx512f << ", AMD " << cpu.amd << ")\n";
  if (!forced && cpu.avx2_fma && !cpu.avx512f) {
    EXPECT_EQ(ek::kernelName(), cpu.amd ? "avx2_zen" : "avx2");
  }
  if (!forced && cpu.avx512f && cpu.avx2_fma) {
    EXPECT_EQ(ek::kernelName(), "avx512");
  }
  // Never a kernel the CPU cannot run.
  EXPECT_TRUE(hasKernel(ek::kernelName()));
  EXPECT_EQ(ek::availableKernels().front(), "scalar");
}

TEST(EmKernels, ForcingSwitchesAndRestores) {
  KernelGuard guard;
  const std::string chosen = ek::kernelName();
  for (const std::string& k : ek::availableKernels()) {
    ASSERT_TRUE(ek::setKernels(k)) << k;
    EXPECT_EQ(ek::kernelName(), k);
    EXPECT_EQ(std::string(ek::kernels().name), k);
  }
  EXPECT_FALSE(ek::setKernels("no_such_kernel"));
  if (!ek::cpuFeatures().avx512f) {
    EXPECT_FALSE(ek::setKernels("avx512"));
  }
  ASSERT_TRUE(ek::setKernels(""));
  EXPECT_EQ(ek::kernelName(), chosen);
}

// The arrays the kernels stream start on a cache line whatever the build's Eigen alignment
// (16 bytes in the portable build): strides hand-computed, pointers checked over sizes that
// leave malloc's usual 16-byte alignment at every offset.
TEST(EmKernels, AlignedArraysStartOnACacheLine) {
  EXPECT_EQ(ek::kAlignment, 64u);
  EXPECT_EQ(ek::alignedStride<double>(0), 0);
  EXPECT_EQ(ek::alignedStride<double>(1), 8);
  EXPECT_EQ(ek::alignedStride<double>(8), 8);
  EXPECT_EQ(ek::alignedStride<double>(9), 16);
  EXPECT_EQ(ek::alignedStride<double>(100001), 100008);
  EXPECT_EQ(ek::alignedStride<float>(1), 16);
  EXPECT_EQ(ek::alignedStride<float>(17), 32);
  auto offset = [](const void* p) { return reinterpret_cast<std::uintptr_t>(p) % ek::kAlignment; };
  std::vector<ek::AlignedVector<double>> keep;  // held, so that each allocation is a new address
  for (std::size_t n = 1; n <= 40; ++n) {
    keep.emplace_back(n, 1.0);
    EXPECT_EQ(offset(keep.back().data()), 0u) << n;
    keep.back().resize(3 * n + 1);  // reallocated
    EXPECT_EQ(offset(keep.back().data()), 0u) << n;
    ek::AlignedVector<float> f(n);
    EXPECT_EQ(offset(f.data()), 0u) << n;
  }
  const ek::AlignedVector<double> big(1u << 20);
  EXPECT_EQ(offset(big.data()), 0u);
}

TEST(EmKernels, ExpWithinTwoUlpOfStdExp) {
  std::vector<double> in;
  for (double x = -708.0; x <= 0.0; x += 0.0137) in.push_back(x);
  in.push_back(0.0);
  in.push_back(-1e-300);
  in.push_back(-745.0);  // below the range: clamped to -708
  for (const std::string& k : ek::availableKernels()) {
    std::vector<double> out(in.size());
    ek::findKernels(k)->exp_non_positive(in.data(), out.data(), static_cast<std::ptrdiff_t>(in.size()));
    double worst = 0.0;
    for (std::size_t i = 0; i < in.size(); ++i) {
      const double ref = std::exp(std::max(in[i], -708.0));
      worst = std::max(worst, std::abs(out[i] - ref) / (ref * std::numeric_limits<double>::epsilon()));
    }
    EXPECT_LE(worst, 2.0) << k;
  }
}

// One block of log-densities, exp/normalisation, delta and moments by each kernel against
// numbers computed here, row by row, for nb = 13 (no multiple of any vector width) rows of
// 3 features and 5 states.
TEST(EmKernels, BlockKernelsAgainstDirectSums) {
  constexpr int m = 3, n = 5, nb = 13, ld = 20;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  std::vector<double> x(static_cast<std::size_t>(m * ld));
  for (double& v : x) v = g(rng);
  std::vector<Eigen::VectorXd> mu;
  std::vector<Eigen::MatrixXd> wh;
  std::vector<double> lc;
  std::vector<const double*> mup, whp;
  for (int j = 0; j < n; ++j) {
    mu.push_back(Eigen::VectorXd::Random(m));
    Eigen::MatrixXd a = Eigen::MatrixXd::Random(m, m);
    const Eigen::MatrixXd r = a * a.transpose() + 0.5 * Eigen::MatrixXd::Identity(m, m);
    const Eigen::MatrixXd l = r.llt().matrixL();
    wh.push_back(l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(m, m)));
    lc.push_back(-1.0 - 0.3 * j);
  }
  for (int j = 0; j < n; ++j) {
    mup.push_back(mu[static_cast<std::size_t>(j)].data());
    whp.push_back(wh[static_cast<std::size_t>(j)].data());
  }
  // Expected: l_ij, w_ij, moments.
  Eigen::MatrixXd l(nb, n), w(nb, n);
  for (int i = 0; i < nb; ++i) {
    Eigen::VectorXd xi(m);
    for (int k = 0; k < m; ++k) xi[k] = x[static_cast<std::size_t>(k * ld + i)];
    for (int j = 0; j < n; ++j)
      l(i, j) = lc[static_cast<std::size_t>(j)] - 0.5 * (wh[static_cast<std::size_t>(j)] * (xi - mu[static_cast<std::size_t>(j)])).squaredNorm();
    const double mx = l.row(i).maxCoeff();
    w.row(i) = (l.row(i).array() - mx).exp();
    w.row(i) /= w.row(i).sum();
  }
  const int kz = 1 + m + m * (m + 1) / 2;
  const Eigen::MatrixXd mom = directMoments(x, ld, m, nb, n, [&](int i, int j) { return w(i, j); });
  double delta_ref = 0.0;
  std::vector<float> ring_ref;
  for (const std::string& k : ek::availableKernels()) {
    SCOPED_TRACE(k);
    const ek::Kernels& kk = *ek::findKernels(k);
    std::vector<double> buf(static_cast<std::size_t>(ek::kColumn * n), 0.0), mx(ek::kColumn), sum(ek::kColumn);
    kk.log_densities(x.data(), ld, nb, m, n, mup.data(), whp.data(), lc.data(), buf.data(), mx.data(), nullptr, 0);
    for (int i = 0; i < nb; ++i) {
      for (int j = 0; j < n; ++j) EXPECT_NEAR(buf[static_cast<std::size_t>(j * ek::kColumn + i)], l(i, j), 1e-13 * std::abs(l(i, j)));
      EXPECT_NEAR(mx[static_cast<std::size_t>(i)], l.row(i).maxCoeff(), 1e-13 * std::abs(l.row(i).maxCoeff()));
    }
    const std::vector<double> prior(static_cast<std::size_t>(n), 1.0 / n);
    EXPECT_EQ(kk.normalise(buf.data(), n, nb, mx.data(), sum.data(), prior.data()), 0);
    for (int i = 0; i < nb; ++i)
      for (int j = 0; j < n; ++j) EXPECT_NEAR(buf[static_cast<std::size_t>(j * ek::kColumn + i)], w(i, j), 1e-15);
    // delta against a ring slot holding w + 0.01 (lag 1) and the slot written: slot 1.
    std::vector<float> ring(static_cast<std::size_t>(2 * n * ek::kBlock), 0.0f);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < nb; ++i) ring[static_cast<std::size_t>(j * ek::kBlock + i)] = static_cast<float>(w(i, j) + 0.01);
    const int old[1] = {0};
    const double delta = kk.ring_delta(buf.data(), n, nb, ring.data(), 1, old, 1);
    EXPECT_NEAR(delta, 0.01 * nb * n, 1e-6);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < nb; ++i)
        EXPECT_EQ(ring[static_cast<std::size_t>((n + j) * ek::kBlock + i)], static_cast<float>(buf[static_cast<std::size_t>(j * ek::kColumn + i)]));
    // The delta's float lanes are the same for every kernel: bit for bit, given the same w.
    if (ring_ref.empty()) {
      delta_ref = delta;
      ring_ref = ring;
    } else {
      std::vector<float> again(ring_ref.begin(), ring_ref.begin() + n * ek::kBlock);
      again.resize(ring_ref.size(), 0.0f);
      std::vector<double> wref(buf.size(), 0.0);
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < nb; ++i) wref[static_cast<std::size_t>(j * ek::kColumn + i)] = ring_ref[static_cast<std::size_t>((n + j) * ek::kBlock + i)];
      const double d_this = kk.ring_delta(wref.data(), n, nb, again.data(), 1, old, 1);
      const double d_scalar = ek::findKernels("scalar")->ring_delta(wref.data(), n, nb, again.data(), 1, old, 1);
      EXPECT_EQ(d_this, d_scalar);
    }
    std::vector<double> lanes(static_cast<std::size_t>(kz * n * ek::kLanes), 0.0);
    kk.moments(x.data(), ld, m, buf.data(), ek::kColumn, n, nb, lanes.data());
    for (int j = 0; j < n; ++j)
      for (int p = 0; p < kz; ++p) {
        double s = 0.0;
        for (int q = 0; q < ek::kLanes; ++q) s += lanes[static_cast<std::size_t>((j * kz + p) * ek::kLanes + q)];
        EXPECT_NEAR(s, mom(p, j), 1e-13 * std::max(1.0, std::abs(mom(p, j)))) << "state " << j << " moment " << p;
      }
  }
  EXPECT_GT(delta_ref, 0.0);
}

// normalise leaves the exp out of a group of rows where a state is the most likely in every row
// (w = 1 before normalisation: exp(0) = 1 exactly) or negligible in every row (w = 0). 45 rows
// (no multiple of a group) of 3 states: state 0 the most likely in rows 0-31, state 1 in 32-44;
// state 2 far below in rows 0-15 (negligible there), close elsewhere. Against exp row by row.
TEST(EmKernels, NormaliseOfRowsWhereAStateIsCertainOrNegligible) {
  constexpr int n = 3, nb = 45;
  std::vector<double> l(static_cast<std::size_t>(n * ek::kColumn), 0.0);
  auto at = [&](int j, int i) -> double& { return l[static_cast<std::size_t>(j * ek::kColumn + i)]; };
  for (int i = 0; i < nb; ++i) {
    at(0, i) = i < 32 ? -1.0 - 0.01 * i : -9.0 - 0.1 * i;
    at(1, i) = i < 32 ? -4.0 : -2.0 + 0.01 * i;
    at(2, i) = i < 16 ? -300.0 : -3.0 - 0.05 * i;
  }
  Eigen::MatrixXd w(nb, n);
  for (int i = 0; i < nb; ++i) {
    const double mx = std::max({at(0, i), at(1, i), at(2, i)});
    for (int j = 0; j < n; ++j) w(i, j) = at(j, i) - mx < ek::kNegligibleLog ? 0.0 : std::exp(at(j, i) - mx);
    w.row(i) /= w.row(i).sum();
  }
  for (const std::string& k : ek::availableKernels()) {
    SCOPED_TRACE(k);
    std::vector<double> buf = l, mx(ek::kColumn, 0.0), sum(ek::kColumn, -1.0);
    for (int i = 0; i < nb; ++i) mx[static_cast<std::size_t>(i)] = std::max({at(0, i), at(1, i), at(2, i)});
    const double prior[n] = {0.2, 0.3, 0.5};
    EXPECT_EQ(ek::findKernels(k)->normalise(buf.data(), n, nb, mx.data(), sum.data(), prior), 0);
    for (int i = 0; i < nb; ++i)
      for (int j = 0; j < n; ++j) {
        const double got = buf[static_cast<std::size_t>(j * ek::kColumn + i)];
        if (w(i, j) == 0.0) {
          EXPECT_EQ(got, 0.0) << "row " << i << " state " << j;
        } else {
          EXPECT_NEAR(got, w(i, j), 1e-15) << "row " << i << " state " << j;
        }
      }
    // The sums before normalisation: rows 0-15 hold 1 + e^-3 (state 2 left out), exactly as
    // 1.0 + exp would add them.
    for (int i = 0; i < 16; ++i) EXPECT_NEAR(sum[static_cast<std::size_t>(i)], 1.0 + std::exp(-3.0 + 0.01 * i), 1e-15);
  }
}

// A row no state explains (its maximum log-density -inf, or NaN) takes the prior c_j, with
// mx_i = 0 and sum_i = 1 (its L(S) term mx_i + log sum_i = 0), and is counted; the other rows
// of its vectors are normalised as usual. 37 rows (no multiple of any width) of 3 states: rows
// 5 and 36 (the last, partial vector) at -inf everywhere, row 11 with a NaN maximum.
TEST(EmKernels, NormaliseGivesUnexplainedRowsThePrior) {
  constexpr int n = 3, nb = 37;
  const double inf = std::numeric_limits<double>::infinity();
  const double prior[n] = {0.2, 0.3, 0.5};
  std::vector<double> l(static_cast<std::size_t>(n * ek::kColumn), 0.0), mx0(ek::kColumn, 0.0);
  auto at = [&](int j, int i) -> double& { return l[static_cast<std::size_t>(j * ek::kColumn + i)]; };
  for (int i = 0; i < nb; ++i) {
    for (int j = 0; j < n; ++j) at(j, i) = -1.0 - 0.5 * j - 0.01 * i;
    mx0[static_cast<std::size_t>(i)] = at(0, i);
  }
  for (int j = 0; j < n; ++j) at(j, 5) = at(j, 36) = -inf;
  mx0[5] = mx0[36] = -inf;
  at(1, 11) = std::numeric_limits<double>::quiet_NaN();
  mx0[11] = std::numeric_limits<double>::quiet_NaN();
  // Hand-computed: e_ij = exp(-0.5 j) for an explained row, whatever i.
  const double total = 1.0 + std::exp(-0.5) + std::exp(-1.0);
  for (const std::string& k : ek::availableKernels()) {
    SCOPED_TRACE(k);
    std::vector<double> buf = l, mx = mx0, sum(ek::kColumn, -1.0);
    EXPECT_EQ(ek::findKernels(k)->normalise(buf.data(), n, nb, mx.data(), sum.data(), prior), 3);
    for (int i = 0; i < nb; ++i) {
      const bool unexplained = i == 5 || i == 11 || i == 36;
      for (int j = 0; j < n; ++j)
        EXPECT_NEAR(buf[static_cast<std::size_t>(j * ek::kColumn + i)], unexplained ? prior[j] : std::exp(-0.5 * j) / total,
                    1e-15)
            << "row " << i << " state " << j;
      EXPECT_NEAR(sum[static_cast<std::size_t>(i)], unexplained ? 1.0 : total, 1e-15) << "row " << i;
      EXPECT_EQ(mx[static_cast<std::size_t>(i)], unexplained ? 0.0 : mx0[static_cast<std::size_t>(i)]) << "row " << i;
    }
  }
}

// The moments leave out a state's sub-block (64 rows) where all its weights are 0: each state's
// sums must still land in its own lanes. nb = 200 rows (sub-blocks 0-63, 64-127, 128-191 and a
// partial 192-199) of 3 features, 5 states: state 0 weighs only rows 0-63, state 1 only rows
// 130-199 (two sub-blocks, one partial), state 2 nowhere, state 3 everywhere, state 4 on every
// third row. The lanes start at 7 (the kernel adds to them): state 2's stay 7 exactly.
TEST(EmKernels, MomentsOfStatesWithoutWeightInASubBlock) {
  constexpr int m = 3, n = 5, nb = 200, ld = ek::kColumn;
  static_assert(nb <= ek::kBlock, "one block");
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.1, 1.0);
  std::vector<double> x(static_cast<std::size_t>(m * ld), 0.0), w(static_cast<std::size_t>(n * ek::kColumn), 0.0);
  for (int k = 0; k < m; ++k)
    for (int i = 0; i < nb; ++i) x[static_cast<std::size_t>(k * ld + i)] = 2.0 * g(rng) + k;
  auto weigh = [&](int j, int i) { w[static_cast<std::size_t>(j * ek::kColumn + i)] = u(rng); };
  for (int i = 0; i < nb; ++i) {
    if (i < 64) weigh(0, i);
    if (i >= 130) weigh(1, i);
    weigh(3, i);
    if (i % 3 == 0) weigh(4, i);
  }
  const int kz = 1 + m + m * (m + 1) / 2;
  const Eigen::MatrixXd mom =
      directMoments(x, ld, m, nb, n, [&](int i, int j) { return w[static_cast<std::size_t>(j * ek::kColumn + i)]; });
  for (const std::string& k : ek::availableKernels()) {
    SCOPED_TRACE(k);
    std::vector<double> lanes(static_cast<std::size_t>(kz * n * ek::kLanes), 7.0);
    ek::findKernels(k)->moments(x.data(), ld, m, w.data(), ek::kColumn, n, nb, lanes.data());
    for (int j = 0; j < n; ++j)
      for (int p = 0; p < kz; ++p) {
        double s = 0.0;
        for (int q = 0; q < ek::kLanes; ++q) s += lanes[static_cast<std::size_t>((j * kz + p) * ek::kLanes + q)] - 7.0;
        EXPECT_NEAR(s, mom(p, j), 1e-12 * std::max(1.0, std::abs(mom(p, j)))) << "state " << j << " moment " << p;
        if (j == 2) {
          for (int q = 0; q < ek::kLanes; ++q) EXPECT_EQ(lanes[static_cast<std::size_t>((j * kz + p) * ek::kLanes + q)], 7.0);
        }
      }
  }
}

// Data for the fit comparisons: places of full covariance, a fraction of values missing.
Eigen::MatrixXd places(int t, int m, int places, double missing, std::uint64_t seed, Mixture* start, int n) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::VectorXd> mu;
  for (int j = 0; j < places; ++j) mu.push_back(Eigen::VectorXd::NullaryExpr(m, [&](Eigen::Index) { return 8.0 * u(rng); }));
  Eigen::MatrixXd x(t, m);
  for (int i = 0; i < t; ++i) {
    const int j = (i / 37) % places;
    for (int k = 0; k < m; ++k) {
      x(i, k) = mu[static_cast<std::size_t>(j)][k] + 0.4 * g(rng) + 0.1 * (k > 0 ? x(i, k - 1) : 0.0);
      if (k != i % m && u(rng) < missing) x(i, k) = std::numeric_limits<double>::quiet_NaN();
    }
  }
  start->weights = Eigen::VectorXd::Constant(n, 1.0 / n);
  for (int j = 0; j < n; ++j) {
    start->means.push_back(mu[static_cast<std::size_t>(j % places)] + 0.5 * Eigen::VectorXd::Ones(m));
    start->covariances.push_back(Eigen::MatrixXd::Identity(m, m));
  }
  return x;
}

// A fit: t rows of m features from `places` Gaussians, n states, a fraction `missing` of ∅;
// its data and start from `places` with a seed, and at most 15 iterations.
struct Case {
  int t, m, places, n;
  double missing;
};
struct CaseFit {
  EmData data;
  Mixture start;
  EmParams params;
  EmResult run() const { return ExpectationMaximization(params).fit(data, start); }
};
CaseFit caseFit(const Case& c, std::uint64_t seed) {
  Mixture start;
  const Eigen::MatrixXd x = places(c.t, c.m, c.places, c.missing, seed + static_cast<std::uint64_t>(c.t), &start, c.n);
  EmParams p;
  p.max_iterations = 15;
  return CaseFit{EmData(x), start, p};
}
std::string caseName(const Case& c) {
  return "t " + std::to_string(c.t) + " m " + std::to_string(c.m) + " n " + std::to_string(c.n);
}

TEST(EmKernels, EveryKernelFitsAsTheScalarReference) {
  KernelGuard guard;
  // M = 4, N = 8 (the benchmark's shape) across block edges; the pattern path; M = 9 (the
  // kernels' general-M code); N = 10 > one pass of 8 states.
  const Case cases[] = {{700, 4, 8, 8, 0.0}, {515, 3, 3, 3, 0.3}, {300, 9, 2, 2, 0.0}, {600, 2, 5, 10, 0.1}};
  for (const Case& c : cases) {
    SCOPED_TRACE(caseName(c));
    const CaseFit fit = caseFit(c, 11);
    ASSERT_TRUE(ek::setKernels("scalar"));
    const EmResult ref = fit.run();
    ASSERT_GT(ref.report.iterations, 3);
    for (const std::string& k : ek::availableKernels()) {
      SCOPED_TRACE(k);
      ASSERT_TRUE(ek::setKernels(k));
      const EmResult r = fit.run();
      EXPECT_EQ(r.report.iterations, ref.report.iterations);
      EXPECT_EQ(r.report.converged, ref.report.converged);
      EXPECT_LE(normwise(r.mixture.weights, ref.mixture.weights), 1e-12);
      for (std::size_t j = 0; j < ref.mixture.means.size(); ++j) {
        EXPECT_LE(normwise(r.mixture.means[j], ref.mixture.means[j]), 1e-12) << j;
        EXPECT_LE(normwise(r.mixture.covariances[j], ref.mixture.covariances[j]), 1e-12) << j;
      }
      EXPECT_LE(normwise(r.responsibilities, ref.responsibilities), 1e-12);
      EXPECT_NEAR(r.report.log_likelihood, ref.report.log_likelihood, 1e-12 * std::abs(ref.report.log_likelihood));
      EXPECT_NEAR(r.report.delta, ref.report.delta, 1e-5 * ref.report.delta);
    }
  }
}

// avx2 and avx2_zen are one body with one set of operations, compiled with two tunings: the
// same operations in the same order, so every result is the same to the last bit (a tuning that
// reordered floating-point arithmetic would show here).
TEST(EmKernels, ZenTunedAvx2GivesTheAvx2KernelsResultsExactly) {
  const ek::Kernels* a = ek::findKernels("avx2");
  const ek::Kernels* z = ek::findKernels("avx2_zen");
  if (!a || !z) {
    GTEST_SKIP() << "needs an AMD CPU with AVX2 + FMA (avx2_zen runs only there)";
  }
  KernelGuard guard;
  const Case cases[] = {{700, 4, 8, 8, 0.0}, {515, 3, 3, 3, 0.3}, {300, 9, 2, 2, 0.0}};
  for (const Case& c : cases) {
    SCOPED_TRACE(caseName(c));
    const CaseFit fit = caseFit(c, 29);
    ASSERT_TRUE(ek::setKernels("avx2"));
    const EmResult ra = fit.run();
    ASSERT_TRUE(ek::setKernels("avx2_zen"));
    const EmResult rz = fit.run();
    ASSERT_GT(ra.report.iterations, 3);
    EXPECT_EQ(rz.report.iterations, ra.report.iterations);
    EXPECT_EQ(rz.report.log_likelihood, ra.report.log_likelihood);
    EXPECT_EQ(rz.report.delta, ra.report.delta);
    EXPECT_TRUE(rz.mixture.weights == ra.mixture.weights);
    for (std::size_t j = 0; j < ra.mixture.means.size(); ++j) {
      EXPECT_TRUE(rz.mixture.means[j] == ra.mixture.means[j]) << j;
      EXPECT_TRUE(rz.mixture.covariances[j] == ra.mixture.covariances[j]) << j;
    }
    EXPECT_TRUE(rz.responsibilities == ra.responsibilities);
  }
  // The exp of the E-step, bit for bit.
  std::vector<double> in, oa, oz;
  for (double v = -708.0; v <= 0.0; v += 0.0173) in.push_back(v);
  oa.resize(in.size());
  oz.resize(in.size());
  a->exp_non_positive(in.data(), oa.data(), static_cast<std::ptrdiff_t>(in.size()));
  z->exp_non_positive(in.data(), oz.data(), static_cast<std::ptrdiff_t>(in.size()));
  EXPECT_TRUE(oa == oz);
}

}  // namespace
}  // namespace core
}  // namespace topo_em

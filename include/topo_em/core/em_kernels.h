// The per-block kernels of EM's E-step and M-step (em.cpp), one body (src/core/em_kernels_body.h)
// compiled once per instruction set and chosen at load time. Internal to topo_em_core: em.cpp
// calls them, tests and benchmarks choose and compare them, the mapper nodelet and the offline
// tool report kernelName(). Plain arrays, no Eigen.
//
// Kernels: "scalar" (one double at a time: the reference, and what non-x86 CPUs run), and on
// x86-64 "sse2" (2 doubles, no FMA), "avx2" (4 doubles, AVX2 + FMA, GCC's generic tuning),
// "avx2_zen" (the same instructions tuned for AMD Zen: chosen on AMD CPUs) and "avx512" (8
// doubles, AVX-512F + FMA). At load time the best one the CPU runs is chosen (avx512 needs
// AVX-512F, avx2 needs AVX2 and FMA, avx2_zen also an AMD CPU); the environment variable
// TOPO_EM_EM_KERNEL=scalar|sse2|avx2|avx2_zen|avx512 forces one (a kernel the CPU cannot run is
// refused with a line on stderr, and the best is used). Each kernel is deterministic; two
// kernels agree to rounding (~1e-15 relative: FMA and the vector width change the order of
// operations); avx2 and avx2_zen give identical results (the same operations in the same order).
#pragma once

#include <cstddef>
#include <new>
#include <string>
#include <vector>

namespace topo_em {
namespace core {
namespace em_kernels {

/// Rows per block: the kernels' arrays hold kBlock rows per column (a state's log-densities or
/// responsibilities, a feature, a moment). The delta ring is laid out per block too (em.cpp).
constexpr int kBlock = 256;
/// Stride of the kernels' double arrays of kBlock rows per column (a state's log-densities or
/// responsibilities, a feature of a block): 8 rows of padding, so that the columns of one row
/// are not 4 KiB apart (loads would wait on unrelated stores: 4K aliasing).
constexpr int kColumn = kBlock + 8;
/// Partial sums of the moments: lanes[(j kz + p) kLanes + q], q < kLanes; a kernel of vector
/// width W adds its sums to lanes 0 .. W-1 (em.cpp adds the kLanes lanes pairwise).
constexpr int kLanes = 8;
/// The delta of eq. (11) is summed in this many float lanes per (state, lag): row i in lane
/// i mod kDeltaLanes, whatever the vector width, so every kernel gives the same delta for the
/// same responsibilities.
constexpr int kDeltaLanes = 16;
/// A term exp(l_ij - max_j l_ij) below e^kNegligibleLog is set to 0 (em.cpp).
constexpr double kNegligibleLog = -70.0;

/// Alignment of the arrays the kernels stream [bytes]: a cache line, and the widest vector
/// (AVX-512's 64 bytes). Eigen aligns its heap arrays to the build's own vector size: 16 bytes in
/// the portable -O3 build, whose Eigen code is SSE2. The kernels are chosen at load time, so
/// there a 64-byte load from such an array could cross a cache line every time (a 32-byte one
/// every other time). On a Zen 5 core, 100 interleaved runs of bench_em: the -O3 build with the
/// avx512 kernel at 1.125x the time of -march=native's with 16-byte arrays, 1.087x with these.
constexpr std::size_t kAlignment = 64;

// The kernels' column arrays (em.cpp's block buffers: kColumn doubles a column) keep every
// column on a cache line only if a column is a whole number of them.
static_assert(kColumn * sizeof(double) % kAlignment == 0, "kColumn must keep columns 64-byte aligned");

/// std::allocator's contract with kAlignment-byte aligned storage (C++17's aligned operator
/// new). Written here because the standard library has no allocator with an alignment
/// parameter, and Eigen's aligned_allocator uses the build's vector size (see kAlignment).
template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor): rebinding
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{kAlignment}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t{kAlignment}); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const noexcept { return true; }
  template <class U>
  bool operator!=(const AlignedAllocator<U>&) const noexcept { return false; }
};
/// A std::vector whose data() is kAlignment-byte aligned.
template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

/// Column stride [elements] of a column-major array of `rows` rows of T whose columns all start
/// on a kAlignment boundary (given an aligned base): rows rounded up to a cache line.
template <class T>
constexpr std::ptrdiff_t alignedStride(std::ptrdiff_t rows) {
  constexpr std::ptrdiff_t per_line = static_cast<std::ptrdiff_t>(kAlignment / sizeof(T));
  return (rows + per_line - 1) / per_line * per_line;
}

/// The kernels of one instruction set. Column strides are kColumn unless said.
struct Kernels {
  const char* name;
  /// Vector width [doubles].
  int width;
  /// l_ij = log_consts[j] - |W_j (x_i - mu_j)|^2 / 2 for nb <= kBlock rows (feature k of row i at
  /// x[k ld + i]) and n states (mu_j = means[j], size m; W_j = whitens[j], m x m lower
  /// triangular column-major: L^-1 of R_j = L L^T) into out[j kColumn + i], and the row maxima
  /// mx[i] = max_j l_ij (as `mx < l ? l : mx` from l_i0: a NaN of state 0 stays, a later state's
  /// is passed over; finite data, means and whiteners give no NaN). While at it, prefetches
  /// [prefetch, prefetch + prefetch_bytes) for writing (the next block's ring: read on demand it
  /// stalls the delta, prefetched in one burst it stalls whoever issues the burst); may be null.
  void (*log_densities)(const double* x, std::ptrdiff_t ld, std::ptrdiff_t nb, int m, int n,
                        const double* const* means, const double* const* whitens, const double* log_consts,
                        double* out, double* mx, const void* prefetch, std::ptrdiff_t prefetch_bytes);
  /// E-step (7) in place: l_ij -> w_ij = e_ij / sum_j e_ij, e_ij = exp(l_ij - mx_i) (0 below
  /// e^kNegligibleLog), and sum[i] = sum_j e_ij, for nb rows of n columns. A row that no state
  /// explains (mx_i not finite: every l_ij is -inf, or a NaN) gets w_ij = prior[j], mx_i = 0 and
  /// sum_i = 1, so that its log-likelihood term mx_i + log sum_i is 0. Returns how many did.
  int (*normalise)(double* l, int n, std::ptrdiff_t nb, double* mx, double* sum, const double* prior);
  /// delta of eq. (11) over nb rows: w (n columns) in float goes to slot `cur`
  /// of ring ([slot][state][row], row stride kBlock) and sum_j sum_lag sum_i |w_ij - ring_old|
  /// over the lags' slots old[0 .. lags) is returned (in float lanes, see kDeltaLanes). The
  /// slot cur may be one of old: it is read first.
  double (*ring_delta)(const double* w, int n, std::ptrdiff_t nb, float* ring, int cur, const int* old, int lags);
  /// M-step raw moments: with z_i = [1, x_ik (k < m), x_ik x_il (l <= k)] (kz = 1 + m +
  /// m(m+1)/2 entries, that order), lanes[(j kz + p) kLanes + q] += partial sums of w_ij z_ip
  /// for nb rows (x: feature k of row i at x[k ld + i]; w: column j at w + j ldw).
  void (*moments)(const double* x, std::ptrdiff_t ld, int m, const double* w, std::ptrdiff_t ldw, int n,
                  std::ptrdiff_t nb, double* lanes);
  /// Conditional expectation of the missing features, E[x_mis | x_obs] = mu_mis + B (x_obs -
  /// mu_obs), for nb rows into column mis[b] of fill: obs holds the k observed features, B =
  /// regression (nm x k, column-major), mu the full mean.
  void (*conditional_mean)(const double* obs, int k, std::ptrdiff_t nb, const double* mu_obs, const int* mis, int nm,
                           const double* mu, const double* regression, double* fill);
  /// out[i] = exp(max(in[i], -708)) for in[i] <= 0, as the E-step computes it (within 2 ulp of
  /// std::exp); for the benchmark's exp rate and the tests.
  void (*exp_non_positive)(const double* in, double* out, std::ptrdiff_t n);
};

/// The kernels EM uses now (chosen at load time, see above; setKernels changes it).
const Kernels& kernels();
/// Its name: "scalar", "sse2", "avx2", "avx2_zen" or "avx512".
std::string kernelName();
/// The kernels this build has and this CPU runs, scalar first, best last.
std::vector<std::string> availableKernels();
/// The kernels of that name, or nullptr when this build lacks them or this CPU cannot run them.
const Kernels* findKernels(const std::string& name);
/// Uses the named kernels from now on (a fit already running keeps the ones it started with).
/// "" = the load-time choice again. False (nothing changes) when unavailable.
bool setKernels(const std::string& name);

/// What the CPU offers, as the dispatcher reads it.
struct CpuFeatures {
  bool sse2 = false;
  bool avx2_fma = false;  ///< AVX2 and FMA
  bool avx512f = false;
  bool amd = false;  ///< made by AMD (picks the Zen-tuned avx2_zen over avx2)
};
/// This CPU's (all false off x86-64).
CpuFeatures cpuFeatures();
/// The dispatcher's choice for a CPU and a TOPO_EM_EM_KERNEL value (nullptr or "" = unset):
/// the requested kernel when this build has it and the CPU runs it, else the best the CPU runs
/// (avx512, avx2_zen, avx2, sse2, scalar). *problem (if given) says why a request was refused, else "".
std::string chooseKernel(const CpuFeatures& cpu, const char* request, std::string* problem = nullptr);

}  // namespace em_kernels
}  // namespace core
}  // namespace topo_em

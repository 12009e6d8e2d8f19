// EM's per-block kernels, once per instruction set, and the load-time choice among them
// (include/topo_em/core/em_kernels.h). The body is src/core/em_kernels_body.h, written once over
// `Simd`; each instruction set below is a `Simd` (its vector type and a dozen operations) and
// that body compiled for its target:
//
//   TOPO_EM_TARGET_BEGIN("sse2")  namespace sse2 { struct Simd {...}; #include body }  TOPO_EM_TARGET_END
//
// plus one line in kTable (the AVX2 operations live in em_kernels_avx2.h: two regions use them).
// The regions also turn off floating-point contraction, so that a kernel fuses exactly where its
// Simd::fma says, in every build (catkin's -std=gnu++17 would let GCC contract a*b + c
// elsewhere, the benchmark's -std=c++17 would not).
#include "topo_em/core/em_kernels.h"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <limits>
#include <utility>

#if defined(__x86_64__) && defined(__GNUC__)
#define TOPO_EM_X86_KERNELS 1
#include <immintrin.h>
#endif

#define TOPO_EM_PRAGMA(x) _Pragma(#x)
#if defined(__clang__)
#define TOPO_EM_TARGET_BEGIN(isa) \
  TOPO_EM_PRAGMA(clang attribute push(__attribute__((target(isa))), apply_to = function))
#define TOPO_EM_TARGET_END TOPO_EM_PRAGMA(clang attribute pop)
#define TOPO_EM_NO_CONTRACT_BEGIN TOPO_EM_PRAGMA(clang fp contract(off))
#define TOPO_EM_NO_CONTRACT_END
#elif defined(__GNUC__)
#define TOPO_EM_TARGET_BEGIN(isa) \
  TOPO_EM_PRAGMA(GCC push_options) TOPO_EM_PRAGMA(GCC target(isa)) TOPO_EM_PRAGMA(GCC optimize("fp-contract=off"))
#define TOPO_EM_TARGET_END TOPO_EM_PRAGMA(GCC pop_options)
#define TOPO_EM_NO_CONTRACT_BEGIN TOPO_EM_PRAGMA(GCC push_options) TOPO_EM_PRAGMA(GCC optimize("fp-contract=off"))
#define TOPO_EM_NO_CONTRACT_END TOPO_EM_PRAGMA(GCC pop_options)
#else
#define TOPO_EM_TARGET_BEGIN(isa)
#define TOPO_EM_TARGET_END
#define TOPO_EM_NO_CONTRACT_BEGIN
#define TOPO_EM_NO_CONTRACT_END
#endif

namespace topo_em {
namespace core {
namespace em_kernels {
namespace {

// ---- scalar: the reference, and the kernels of every other CPU --------------------------------
TOPO_EM_NO_CONTRACT_BEGIN
namespace scalar {
struct Simd {
  static constexpr const char* kName = "scalar";
  static constexpr int kWidth = 1, kFloatWidth = 1, kTileStates = 2, kTileMoments = 6;
  using V = double;
  using Vf = float;
  static V load(const double* p) { return *p; }
  static void store(double* p, V v) { *p = v; }
  static V set1(double v) { return v; }
  static V add(V a, V b) { return a + b; }
  static V sub(V a, V b) { return a - b; }
  static V mul(V a, V b) { return a * b; }
  static V div(V a, V b) { return a / b; }
  static V fma(V a, V b, V c) { return a * b + c; }   // not fused: no contraction in this region
  static V fnma(V a, V b, V c) { return c - a * b; }
  static V max(V a, V b) { return a > b ? a : b; }    // NaN: b, as MAXPD
  static V zeroWhereLess(V a, V limit, V e) { return a < limit ? 0.0 : e; }
  static bool allLess(V a, V limit) { return a < limit; }  // every lane (NaN: false)
  static V exp2k(V t) {  // 2^k from t = k + 1.5 * 2^52: its low bits hold k
    std::int64_t bits;
    std::memcpy(&bits, &t, sizeof bits);
    bits = (bits - (0x4338000000000000 - 1023)) << 52;
    double s;
    std::memcpy(&s, &bits, sizeof s);
    return s;
  }
  static Vf loadf(const float* p) { return *p; }
  static void storef(float* p, Vf v) { *p = v; }
  static Vf set1f(float v) { return v; }
  static Vf addf(Vf a, Vf b) { return a + b; }
  static Vf subf(Vf a, Vf b) { return a - b; }
  static Vf absf(Vf a) { return std::abs(a); }
  static Vf toFloat(const double* p) { return static_cast<float>(*p); }
};
#include "em_kernels_body.h"
}  // namespace scalar
TOPO_EM_NO_CONTRACT_END

#if defined(TOPO_EM_X86_KERNELS)
// ---- SSE2: 2 doubles, no FMA (every x86-64 CPU) ----------------------------------------------
TOPO_EM_TARGET_BEGIN("sse2")
namespace sse2 {
struct Simd {
  static constexpr const char* kName = "sse2";
  static constexpr int kWidth = 2, kFloatWidth = 4, kTileStates = 2, kTileMoments = 6;
  using V = __m128d;
  using Vf = __m128;
  static V load(const double* p) { return _mm_loadu_pd(p); }
  static void store(double* p, V v) { _mm_storeu_pd(p, v); }
  static V set1(double v) { return _mm_set1_pd(v); }
  static V add(V a, V b) { return _mm_add_pd(a, b); }
  static V sub(V a, V b) { return _mm_sub_pd(a, b); }
  static V mul(V a, V b) { return _mm_mul_pd(a, b); }
  static V div(V a, V b) { return _mm_div_pd(a, b); }
  static V fma(V a, V b, V c) { return _mm_add_pd(_mm_mul_pd(a, b), c); }
  static V fnma(V a, V b, V c) { return _mm_sub_pd(c, _mm_mul_pd(a, b)); }
  static V max(V a, V b) { return _mm_max_pd(a, b); }
  static V zeroWhereLess(V a, V limit, V e) { return _mm_andnot_pd(_mm_cmplt_pd(a, limit), e); }
  static bool allLess(V a, V limit) { return _mm_movemask_pd(_mm_cmplt_pd(a, limit)) == 0x3; }
  static V exp2k(V t) {
    const __m128i bits = _mm_sub_epi64(_mm_castpd_si128(t), _mm_set1_epi64x(0x4338000000000000 - 1023));
    return _mm_castsi128_pd(_mm_slli_epi64(bits, 52));
  }
  static Vf loadf(const float* p) { return _mm_loadu_ps(p); }
  static void storef(float* p, Vf v) { _mm_storeu_ps(p, v); }
  static Vf set1f(float v) { return _mm_set1_ps(v); }
  static Vf addf(Vf a, Vf b) { return _mm_add_ps(a, b); }
  static Vf subf(Vf a, Vf b) { return _mm_sub_ps(a, b); }
  static Vf absf(Vf a) { return _mm_andnot_ps(_mm_set1_ps(-0.0f), a); }
  static Vf toFloat(const double* p) {
    return _mm_movelh_ps(_mm_cvtpd_ps(_mm_loadu_pd(p)), _mm_cvtpd_ps(_mm_loadu_pd(p + 2)));
  }
};
#include "em_kernels_body.h"
}  // namespace sse2
TOPO_EM_TARGET_END

// ---- AVX2 + FMA: 4 doubles ---------------------------------------------------------------------
// Twice, from the one body: with GCC's generic tuning (every AVX2 CPU), and tuned for AMD Zen
// (picked on AMD CPUs). The two emit the same instructions in nearly the same order (the same
// arithmetic: results are identical), but on a Zen 3 core the generic build ran 1.06-1.07x the
// -march=native one in 150-200 interleaved runs and the Zen-tuned one 1.006-1.022x (README,
// Benchmarks): the difference is scheduling and code placement, not instruction choice. This is
// what OpenBLAS's DYNAMIC_ARCH does with per-core kernels.
TOPO_EM_TARGET_BEGIN("avx2,fma")
namespace avx2 {
#include "em_kernels_avx2.h"
struct Simd : Avx2 {
  static constexpr const char* kName = "avx2";
};
#include "em_kernels_body.h"
}  // namespace avx2
TOPO_EM_TARGET_END

TOPO_EM_TARGET_BEGIN("avx2,fma,tune=znver3")
namespace avx2_zen {
#include "em_kernels_avx2.h"
struct Simd : Avx2 {
  static constexpr const char* kName = "avx2_zen";
};
#include "em_kernels_body.h"
}  // namespace avx2_zen
TOPO_EM_TARGET_END

// ---- AVX-512F + FMA: 8 doubles ---------------------------------------------------------------
TOPO_EM_TARGET_BEGIN("avx512f,avx2,fma")
#if defined(__GNUC__) && !defined(__clang__)
// GCC 12's avx512fintrin.h trips its own -Wmaybe-uninitialized (the `__Y = __Y` of
// _mm512_undefined_pd, PR 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
namespace avx512 {
struct Simd {
  static constexpr const char* kName = "avx512";
  // 32 registers: a 4 x 6 tile.
  static constexpr int kWidth = 8, kFloatWidth = 16, kTileStates = 4, kTileMoments = 6;
  using V = __m512d;
  using Vf = __m512;
  static V load(const double* p) { return _mm512_loadu_pd(p); }
  static void store(double* p, V v) { _mm512_storeu_pd(p, v); }
  static V set1(double v) { return _mm512_set1_pd(v); }
  static V add(V a, V b) { return _mm512_add_pd(a, b); }
  static V sub(V a, V b) { return _mm512_sub_pd(a, b); }
  static V mul(V a, V b) { return _mm512_mul_pd(a, b); }
  static V div(V a, V b) { return _mm512_div_pd(a, b); }
  static V fma(V a, V b, V c) { return _mm512_fmadd_pd(a, b, c); }
  static V fnma(V a, V b, V c) { return _mm512_fnmadd_pd(a, b, c); }
  static V max(V a, V b) { return _mm512_max_pd(a, b); }
  static V zeroWhereLess(V a, V limit, V e) {
    return _mm512_mask_mov_pd(e, _mm512_cmp_pd_mask(a, limit, _CMP_LT_OQ), _mm512_setzero_pd());
  }
  static bool allLess(V a, V limit) { return _mm512_cmp_pd_mask(a, limit, _CMP_LT_OQ) == 0xFF; }
  static V exp2k(V t) {
    const __m512i bits = _mm512_sub_epi64(_mm512_castpd_si512(t), _mm512_set1_epi64(0x4338000000000000 - 1023));
    return _mm512_castsi512_pd(_mm512_slli_epi64(bits, 52));
  }
  static Vf loadf(const float* p) { return _mm512_loadu_ps(p); }
  static void storef(float* p, Vf v) { _mm512_storeu_ps(p, v); }
  static Vf set1f(float v) { return _mm512_set1_ps(v); }
  static Vf addf(Vf a, Vf b) { return _mm512_add_ps(a, b); }
  static Vf subf(Vf a, Vf b) { return _mm512_sub_ps(a, b); }
  static Vf absf(Vf a) { return _mm512_abs_ps(a); }
  static Vf toFloat(const double* p) {
    const __m256 lo = _mm512_cvtpd_ps(_mm512_loadu_pd(p)), hi = _mm512_cvtpd_ps(_mm512_loadu_pd(p + 8));
    return _mm512_castpd_ps(
        _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_castps_pd(lo)), _mm256_castps_pd(hi), 1));
  }
};
#include "em_kernels_body.h"
}  // namespace avx512
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
TOPO_EM_TARGET_END
#endif  // TOPO_EM_X86_KERNELS

// ---- the choice ------------------------------------------------------------------------------

struct Entry {
  const Kernels* kernels;
  bool (*runs)(const CpuFeatures&);
};
// Worst to best. Adding an instruction set: its Simd and body above, and one line here.
const Entry kTable[] = {
    {&scalar::kKernels, [](const CpuFeatures&) { return true; }},
#if defined(TOPO_EM_X86_KERNELS)
    {&sse2::kKernels, [](const CpuFeatures& c) { return c.sse2; }},
    {&avx2::kKernels, [](const CpuFeatures& c) { return c.avx2_fma; }},
    {&avx2_zen::kKernels, [](const CpuFeatures& c) { return c.avx2_fma && c.amd; }},
    {&avx512::kKernels, [](const CpuFeatures& c) { return c.avx512f && c.avx2_fma; }},
#endif
};

const Entry* find(const std::string& name) {
  for (const Entry& e : kTable)
    if (name == e.kernels->name) return &e;
  return nullptr;
}

const Kernels* loadTimeChoice() {
  std::string problem;
  const std::string name = chooseKernel(cpuFeatures(), std::getenv("TOPO_EM_EM_KERNEL"), &problem);
  if (!problem.empty()) std::cerr << "topo_em: " << problem << "\n";
  return find(name)->kernels;
}

std::atomic<const Kernels*>& current() {
  static std::atomic<const Kernels*> chosen{loadTimeChoice()};
  return chosen;
}

// Chosen when the library loads, not at the first fit.
const bool kChosenAtLoad = current().load() != nullptr;

}  // namespace

CpuFeatures cpuFeatures() {
  CpuFeatures c;
#if defined(TOPO_EM_X86_KERNELS)
  __builtin_cpu_init();
  c.sse2 = __builtin_cpu_supports("sse2");
  c.avx2_fma = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  c.avx512f = __builtin_cpu_supports("avx512f");
  c.amd = __builtin_cpu_is("amd");
#endif
  return c;
}

std::string chooseKernel(const CpuFeatures& cpu, const char* request, std::string* problem) {
  if (problem) problem->clear();
  const Entry* best = &kTable[0];
  for (const Entry& e : kTable)
    if (e.runs(cpu)) best = &e;
  if (request == nullptr || *request == '\0' || std::string(request) == "auto") return best->kernels->name;
  const Entry* asked = find(request);
  if (asked && asked->runs(cpu)) return asked->kernels->name;
  if (problem) {
    *problem = "TOPO_EM_EM_KERNEL=" + std::string(request) +
               (asked ? ": this CPU cannot run it" : ": no such kernel in this build (scalar, sse2, avx2, avx2_zen, avx512)") +
               "; using " + best->kernels->name;
  }
  return best->kernels->name;
}

const Kernels& kernels() { return *current().load(std::memory_order_acquire); }

std::string kernelName() { return kernels().name; }

std::vector<std::string> availableKernels() {
  std::vector<std::string> out;
  const CpuFeatures cpu = cpuFeatures();
  for (const Entry& e : kTable)
    if (e.runs(cpu)) out.push_back(e.kernels->name);
  return out;
}

const Kernels* findKernels(const std::string& name) {
  const Entry* e = find(name);
  return (e && e->runs(cpuFeatures())) ? e->kernels : nullptr;
}

bool setKernels(const std::string& name) {
  const Kernels* k = name.empty() ? loadTimeChoice() : findKernels(name);
  if (!k) return false;
  current().store(k, std::memory_order_release);
  return true;
}

}  // namespace em_kernels
}  // namespace core
}  // namespace topo_em

// The AVX2 + FMA `Simd` operations (4 doubles), without their name: em_kernels.cpp includes this
// inside each target region that compiles the kernel body for AVX2 (generic tuning, and tuned for
// AMD Zen), so that the operations are compiled, and inlined, with that region's options.
// Included only there; no include guard on purpose.
struct Avx2 {
  // 16 registers: a 2 x 5 moment tile is 10 accumulators, 2 weights and one z (M = 4: kz = 15
  // = 3 tiles of 5).
  static constexpr int kWidth = 4, kFloatWidth = 8, kTileStates = 2, kTileMoments = 5;
  using V = __m256d;
  using Vf = __m256;
  static V load(const double* p) { return _mm256_loadu_pd(p); }
  static void store(double* p, V v) { _mm256_storeu_pd(p, v); }
  static V set1(double v) { return _mm256_set1_pd(v); }
  static V add(V a, V b) { return _mm256_add_pd(a, b); }
  static V sub(V a, V b) { return _mm256_sub_pd(a, b); }
  static V mul(V a, V b) { return _mm256_mul_pd(a, b); }
  static V div(V a, V b) { return _mm256_div_pd(a, b); }
  static V fma(V a, V b, V c) { return _mm256_fmadd_pd(a, b, c); }
  static V fnma(V a, V b, V c) { return _mm256_fnmadd_pd(a, b, c); }
  static V max(V a, V b) { return _mm256_max_pd(a, b); }
  static V zeroWhereLess(V a, V limit, V e) { return _mm256_andnot_pd(_mm256_cmp_pd(a, limit, _CMP_LT_OQ), e); }
  static bool allLess(V a, V limit) { return _mm256_movemask_pd(_mm256_cmp_pd(a, limit, _CMP_LT_OQ)) == 0xF; }
  static V exp2k(V t) {
    const __m256i bits = _mm256_sub_epi64(_mm256_castpd_si256(t), _mm256_set1_epi64x(0x4338000000000000 - 1023));
    return _mm256_castsi256_pd(_mm256_slli_epi64(bits, 52));
  }
  static Vf loadf(const float* p) { return _mm256_loadu_ps(p); }
  static void storef(float* p, Vf v) { _mm256_storeu_ps(p, v); }
  static Vf set1f(float v) { return _mm256_set1_ps(v); }
  static Vf addf(Vf a, Vf b) { return _mm256_add_ps(a, b); }
  static Vf subf(Vf a, Vf b) { return _mm256_sub_ps(a, b); }
  static Vf absf(Vf a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
  static Vf toFloat(const double* p) {
    const __m128 lo = _mm256_cvtpd_ps(_mm256_loadu_pd(p)), hi = _mm256_cvtpd_ps(_mm256_loadu_pd(p + 4));
    return _mm256_insertf128_ps(_mm256_castps128_ps256(lo), hi, 1);
  }
};

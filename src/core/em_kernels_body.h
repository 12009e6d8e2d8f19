// The body of EM's per-block kernels (include/topo_em/core/em_kernels.h), written once over a
// vector type. src/core/em_kernels.cpp includes this file once per instruction set, inside a
// namespace that defines `Simd` (the vector type and its operations, see there) and inside
// that instruction set's target region; no include guard on purpose. Nothing here has external
// linkage (em_kernels.cpp wraps it in an anonymous namespace), so no inline function compiled
// for one target can be picked by the linker for another.
//
// Vectors run along the rows of a block (W = Simd::kWidth rows at a time), as the data are
// column-major (a feature, a state's column, a moment: kBlock contiguous rows). A block's last
// partial vector reads its rows through a zero-padded copy, never past the caller's arrays.

// ---- small helpers ---------------------------------------------------------------------------

// std::numeric_limits<double>::denorm_min(): for v >= 0, v < this holds for v = 0 alone (the
// kernels' "every lane exactly 0" tests; a NaN fails it).
constexpr double kSmallestDenormal = 4.9406564584124654e-324;

using V = Simd::V;
using Vf = Simd::Vf;
constexpr int W = Simd::kWidth;
constexpr int Wf = Simd::kFloatWidth;
static_assert(kBlock % W == 0 && kDeltaLanes % Wf == 0 && W <= kLanes, "vector width");

// The first `count` (< W) doubles at p, the rest 0.
inline V loadPartial(const double* p, std::ptrdiff_t count) {
  alignas(64) double tmp[W] = {};
  for (std::ptrdiff_t q = 0; q < count; ++q) tmp[q] = p[q];
  return Simd::load(tmp);
}

// v with its lanes from `count` (< W) on set to 0.
inline V keepFirst(V v, std::ptrdiff_t count) {
  alignas(64) double tmp[W];
  Simd::store(tmp, v);
  for (std::ptrdiff_t q = count; q < W; ++q) tmp[q] = 0.0;
  return Simd::load(tmp);
}

inline V loadRows(const double* p, std::ptrdiff_t count) { return count >= W ? Simd::load(p) : loadPartial(p, count); }

// exp(x[q]) for x in [-708, 0], q < K, as expNonPositiveOne (gaussian.h) computes it: 2^k exp(r)
// with k = round(x / ln 2) by the 1.5 * 2^52 trick, r = x - k ln 2 (Cody-Waite), exp(r) by its
// degree-12 Taylor polynomial (Horner, fused where the target has FMA), 2^k from t's low bits.
// K independent vectors at once: one Horner chain is ~15 dependent FMAs, whose latency K
// chains in flight hide.
template <int K>
inline void expNonPositive(V* x) {
  const V log2e = Simd::set1(1.4426950408889634074), magic = Simd::set1(6755399441055744.0);
  const V ln2_hi = Simd::set1(6.93147180369123816490e-01), ln2_lo = Simd::set1(1.90821492927058770002e-10);
  constexpr double kCoefficients[] = {1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
                                      1.0 / 5040.0,     1.0 / 720.0,     1.0 / 120.0,    1.0 / 24.0,
                                      1.0 / 6.0,        0.5,             1.0,            1.0};
  V t[K], r[K], p[K];
#pragma GCC unroll 8
  for (int q = 0; q < K; ++q) {
    t[q] = Simd::fma(x[q], log2e, magic);
    const V k = Simd::sub(t[q], magic);
    r[q] = Simd::fnma(k, ln2_lo, Simd::fnma(k, ln2_hi, x[q]));
    p[q] = Simd::set1(1.0 / 479001600.0);
  }
#pragma GCC unroll 12
  for (double c : kCoefficients) {
    const V cv = Simd::set1(c);
#pragma GCC unroll 8
    for (int q = 0; q < K; ++q) p[q] = Simd::fma(p[q], r[q], cv);
  }
#pragma GCC unroll 8
  for (int q = 0; q < K; ++q) x[q] = Simd::mul(p[q], Simd::exp2k(t[q]));
}

// ---- E-step: log-densities and row maxima ----------------------------------------------------

// States per pass over the rows: their broadcast parameters stay in L1 (<= 8 x 45 vectors).
constexpr int kStatesPerPass = 8;

// R row vectors (the last one holding `count` - (R - 1) W rows, padded) of logDensitiesFixed,
// states j0 .. j0 + nj: R independent chains per state.
template <int kM, int R>
inline void densityRows(const double* x, std::ptrdiff_t ld, std::ptrdiff_t count, int j0, int nj, const V* par,
                        double* out, double* mx) {
  constexpr int kP = kM + kM * (kM + 1) / 2 + 1;
  V xv[R][kM], m[R];
#pragma GCC unroll 2
  for (int r = 0; r < R; ++r) {
#pragma GCC unroll 16
    for (int k = 0; k < kM; ++k) xv[r][k] = loadRows(x + k * ld + r * W, count - r * W);
    m[r] = j0 == 0 ? Simd::set1(0.0) : Simd::load(mx + r * W);
  }
  for (int jj = 0; jj < nj; ++jj) {
    const V* p = par + jj * kP;
    V d[R][kM], maha[R];
#pragma GCC unroll 2
    for (int r = 0; r < R; ++r)
#pragma GCC unroll 16
      for (int k = 0; k < kM; ++k) d[r][k] = Simd::sub(xv[r][k], p[k]);
    const V* w = p + kM;
#pragma GCC unroll 16
    for (int k = 0; k < kM; ++k) {
      V z[R];
#pragma GCC unroll 2
      for (int r = 0; r < R; ++r) z[r] = Simd::mul(w[0], d[r][0]);
#pragma GCC unroll 16
      for (int l = 1; l <= k; ++l)
#pragma GCC unroll 2
        for (int r = 0; r < R; ++r) z[r] = Simd::fma(w[l], d[r][l], z[r]);
      w += k + 1;
#pragma GCC unroll 2
      for (int r = 0; r < R; ++r) maha[r] = k == 0 ? Simd::mul(z[r], z[r]) : Simd::fma(z[r], z[r], maha[r]);
    }
#pragma GCC unroll 2
    for (int r = 0; r < R; ++r) {
      // log c - maha / 2, exact in the halving: the same rounding with or without FMA.
      V l = Simd::fma(Simd::set1(-0.5), maha[r], *w);
      if (count - r * W < W) l = keepFirst(l, count - r * W);  // padding rows: 0, finite
      Simd::store(out + (j0 + jj) * kColumn + r * W, l);
      m[r] = (j0 + jj == 0) ? l : Simd::max(l, m[r]);  // max(l, m) = l > m ? l : m, as `m < l ? l : m`
    }
  }
#pragma GCC unroll 2
  for (int r = 0; r < R; ++r) Simd::store(mx + r * W, m[r]);
}

// Prefetches [next, end) a cache line at a time, `per_step` lines per step(): spreads the
// prefetch of the next block's ring over this block's log-densities (see Kernels).
struct Prefetch {
  const char* next;
  const char* end;
  std::ptrdiff_t per_step;
  inline void step() {
    for (std::ptrdiff_t q = 0; q < per_step && next < end; ++q, next += 64) __builtin_prefetch(next, 1, 3);
  }
};

template <int kM>
void logDensitiesFixed(const double* x, std::ptrdiff_t ld, std::ptrdiff_t nb, int n, const double* const* means,
                       const double* const* whitens, const double* log_consts, double* out, double* mx,
                       Prefetch* prefetch) {
  // Per state: mu_k (kM), the lower triangle of W row by row (kM (kM + 1) / 2), log c_j - ...
  constexpr int kP = kM + kM * (kM + 1) / 2 + 1;
  V par[kStatesPerPass * kP];
  for (int j0 = 0; j0 < n; j0 += kStatesPerPass) {
    const int nj = n - j0 < kStatesPerPass ? n - j0 : kStatesPerPass;
    for (int jj = 0; jj < nj; ++jj) {
      V* p = par + jj * kP;
      const double* mu = means[j0 + jj];
      const double* w = whitens[j0 + jj];
      for (int k = 0; k < kM; ++k) p[k] = Simd::set1(mu[k]);
      int c = kM;
      for (int k = 0; k < kM; ++k)
        for (int l = 0; l <= k; ++l) p[c++] = Simd::set1(w[k + l * kM]);
      p[c] = Simd::set1(log_consts[j0 + jj]);
    }
    std::ptrdiff_t i = 0;
    for (; i + 2 * W <= nb; i += 2 * W) {
      prefetch->step();
      densityRows<kM, 2>(x + i, ld, 2 * W, j0, nj, par, out + i, mx + i);
    }
    for (; i < nb; i += W) densityRows<kM, 1>(x + i, ld, nb - i, j0, nj, par, out + i, mx + i);
  }
}

void logDensitiesDynamic(const double* x, std::ptrdiff_t ld, std::ptrdiff_t nb, int m, int n,
                         const double* const* means, const double* const* whitens, const double* log_consts,
                         double* out, double* mx) {
  double d[64];  // m <= 64 here: the caller takes larger m elsewhere (see logDensities)
  for (int j = 0; j < n; ++j) {
    const double* mu = means[j];
    const double* w = whitens[j];
    for (std::ptrdiff_t i = 0; i < nb; ++i) {
      for (int k = 0; k < m; ++k) d[k] = x[k * ld + i] - mu[k];
      double maha = 0.0;
      for (int k = 0; k < m; ++k) {
        double z = w[k] * d[0];
        for (int l = 1; l <= k; ++l) z += w[k + l * m] * d[l];
        maha += z * z;
      }
      const double l = log_consts[j] - 0.5 * maha;
      out[j * kColumn + i] = l;
      mx[i] = (j == 0 || mx[i] < l) ? l : mx[i];
    }
  }
  for (std::ptrdiff_t i = nb; i % W != 0; ++i) {  // padding rows, as the fixed kernels leave them
    for (int j = 0; j < n; ++j) out[j * kColumn + i] = 0.0;
    mx[i] = 0.0;
  }
}

template <int... kMs>
struct DensityTable {
  using Fn = void (*)(const double*, std::ptrdiff_t, std::ptrdiff_t, int, const double* const*, const double* const*,
                      const double*, double*, double*, Prefetch*);
  static constexpr int kMaxFixed = sizeof...(kMs);
  static constexpr Fn kFixed[sizeof...(kMs)] = {&logDensitiesFixed<kMs>...};
};
using Densities = DensityTable<1, 2, 3, 4, 5, 6, 7, 8>;

void logDensities(const double* x, std::ptrdiff_t ld, std::ptrdiff_t nb, int m, int n, const double* const* means,
                  const double* const* whitens, const double* log_consts, double* out, double* mx,
                  const void* prefetch, std::ptrdiff_t prefetch_bytes) {
  if (m >= 1 && m <= Densities::kMaxFixed) {
    const std::ptrdiff_t steps = ((n + kStatesPerPass - 1) / kStatesPerPass) * (nb / (2 * W)) + 1;
    Prefetch pf{static_cast<const char*>(prefetch), static_cast<const char*>(prefetch) + (prefetch ? prefetch_bytes : 0),
                (prefetch_bytes / 64 + steps - 1) / steps};
    Densities::kFixed[m - 1](x, ld, nb, n, means, whitens, log_consts, out, mx, &pf);
  } else if (m <= 64) {
    logDensitiesDynamic(x, ld, nb, m, n, means, whitens, log_consts, out, mx);
  } else {  // beyond any feature space topo_em maps; one state's row at a time, no scratch limit
    for (int j = 0; j < n; ++j)
      for (std::ptrdiff_t i = 0; i < nb; ++i) {
        double maha = 0.0;
        for (int k = 0; k < m; ++k) {
          double z = 0.0;
          for (int l = 0; l <= k; ++l) z += whitens[j][k + l * m] * (x[l * ld + i] - means[j][l]);
          maha += z * z;
        }
        const double l = log_consts[j] - 0.5 * maha;
        out[j * kColumn + i] = l;
        mx[i] = (j == 0 || mx[i] < l) ? l : mx[i];
      }
    for (std::ptrdiff_t i = nb; i % W != 0; ++i) {
      for (int j = 0; j < n; ++j) out[j * kColumn + i] = 0.0;
      mx[i] = 0.0;
    }
  }
}

// ---- E-step: exp, sums, normalisation --------------------------------------------------------

int normalise(double* l, int n, std::ptrdiff_t nb, double* mx, double* sum, const double* prior) {
  const V lowest = Simd::set1(-708.0), negligible = Simd::set1(kNegligibleLog), one = Simd::set1(1.0);
  // Rows no state explains (mx_i not finite): computed as l_i = 0, mx_i = 0 (w = 1/N, no 0/0),
  // then given the prior below. One vector test per W rows finds them: mx < inf and -mx < inf
  // (a NaN fails both), so a block every state explains (all but the rarest) pays nb / W tests.
  const V infinity = Simd::set1(std::numeric_limits<double>::infinity()), zero = Simd::set1(0.0);
  int unexplained[kBlock];
  int nu = 0;
  for (std::ptrdiff_t i = 0; i < nb; i += W) {
    const V v = loadRows(mx + i, nb - i);
    if (Simd::allLess(v, infinity) && Simd::allLess(Simd::sub(zero, v), infinity)) continue;
    for (std::ptrdiff_t q = i; q < i + W && q < nb; ++q)
      if (!(std::abs(mx[q]) <= std::numeric_limits<double>::max())) {
        unexplained[nu++] = static_cast<int>(q);
        for (int j = 0; j < n; ++j) l[j * kColumn + q] = 0.0;
        mx[q] = 0.0;
      }
  }
  // Whole vectors (the padding rows of a block's last vector hold 0, see logDensities), one
  // state's column at a time (streams, not N lines per row), kExp vectors of it at once (kExp
  // independent exp chains). sum = ((e_0 + e_1) + e_2) ..: the sum in state order.
  // Where every term of the kExp vectors is negligible (a state far from kExp W consecutive
  // rows: one place's rows, for every other place's state), their w is 0 whatever the exp
  // gives: it is not computed. The same results to the bit (sum + 0 = sum), in fewer exps.
  // Where every term is e^0 (this state is the rows' most likely one: a = 0 in every lane), w is
  // 1 whatever, as expNonPositive gives exp(0) = 1 exactly (k = 0, r = 0, the polynomial's last
  // coefficient 1): not computed either. -a < the smallest denormal holds for a = 0 only (a <= 0).
  const std::ptrdiff_t padded = (nb + W - 1) / W * W;
  constexpr int kExp = 4;
  const V smallest = Simd::set1(kSmallestDenormal);
  for (int j = 0; j < n; ++j) {
    double* lj = l + j * kColumn;
    for (std::ptrdiff_t i = 0; i < padded; i += kExp * W) {
      const int vectors = padded - i >= kExp * W ? kExp : static_cast<int>((padded - i) / W);
      V a[kExp], e[kExp];
      bool negligible_all = true, one_all = true;
#pragma GCC unroll 4
      for (int q = 0; q < kExp; ++q) {
        // max(-708, a): a < -708 ? -708 : a, NaN kept (expNonPositive's range; 0 below anyway).
        a[q] = q < vectors ? Simd::max(lowest, Simd::sub(Simd::load(lj + i + q * W), Simd::load(mx + i + q * W)))
                           : Simd::set1(0.0);
        e[q] = a[q];
        negligible_all = negligible_all && (q >= vectors || Simd::allLess(a[q], negligible));
        one_all = one_all && Simd::allLess(Simd::sub(zero, a[q]), smallest);
      }
      if (one_all) {
#pragma GCC unroll 4
        for (int q = 0; q < kExp; ++q) {
          if (q >= vectors) break;
          Simd::store(lj + i + q * W, one);
          Simd::store(sum + i + q * W, j == 0 ? one : Simd::add(Simd::load(sum + i + q * W), one));
        }
        continue;
      }
      if (negligible_all) {
#pragma GCC unroll 4
        for (int q = 0; q < kExp; ++q) {
          if (q >= vectors) break;
          Simd::store(lj + i + q * W, zero);
          if (j == 0) Simd::store(sum + i + q * W, zero);
        }
        continue;
      }
      expNonPositive<kExp>(e);
#pragma GCC unroll 4
      for (int q = 0; q < kExp; ++q) {
        if (q >= vectors) break;
        const V w = Simd::zeroWhereLess(a[q], negligible, e[q]);
        Simd::store(lj + i + q * W, w);
        Simd::store(sum + i + q * W, j == 0 ? w : Simd::add(Simd::load(sum + i + q * W), w));
      }
    }
  }
  alignas(64) double inv[kBlock];
  for (std::ptrdiff_t i = 0; i < padded; i += W) Simd::store(inv + i, Simd::div(one, Simd::load(sum + i)));
  for (int j = 0; j < n; ++j) {
    double* lj = l + j * kColumn;
    for (std::ptrdiff_t i = 0; i < padded; i += W) Simd::store(lj + i, Simd::mul(Simd::load(lj + i), Simd::load(inv + i)));
  }
  for (int u = 0; u < nu; ++u) {
    const int i = unexplained[u];
    for (int j = 0; j < n; ++j) l[j * kColumn + i] = prior[j];
    sum[i] = 1.0;  // with mx_i = 0: the row's L(S) term mx_i + log sum_i is 0
  }
  return nu;
}

// ---- delta (11) against the ring -------------------------------------------------------------

// Lags summed at once: kLagsAtOnce x kDeltaLanes / Wf independent accumulators, each lag's
// lanes the same sums as one lag at a time.
constexpr int kLagsAtOnce = 4;

double ringDelta(const double* w, int n, std::ptrdiff_t nb, float* ring, int cur, const int* old, int lags) {
  constexpr int kAcc = kDeltaLanes / Wf;
  const std::ptrdiff_t nb_full = nb - nb % kDeltaLanes;
  alignas(64) float wf[kBlock];
  double d = 0.0;
  for (int j = 0; j < n; ++j) {
    const double* wj = w + j * kColumn;
    std::ptrdiff_t i = 0;
    for (; i < nb_full; i += Wf) Simd::storef(wf + i, Simd::toFloat(wj + i));
    for (; i < nb; ++i) wf[i] = static_cast<float>(wj[i]);
    for (int lag0 = 0; lag0 < lags; lag0 += kLagsAtOnce) {
      const int nl = lags - lag0 < kLagsAtOnce ? lags - lag0 : kLagsAtOnce;
      const float* o[kLagsAtOnce];
      for (int g = 0; g < kLagsAtOnce; ++g)  // unused lags read lag0's slot, and are not added
        o[g] = ring + (static_cast<std::ptrdiff_t>(old[lag0 + (g < nl ? g : 0)]) * n + j) * kBlock;
      Vf acc[kLagsAtOnce][kAcc];
      for (int g = 0; g < kLagsAtOnce; ++g)
        for (int a = 0; a < kAcc; ++a) acc[g][a] = Simd::set1f(0.0f);
      for (i = 0; i < nb_full; i += kDeltaLanes)
#pragma GCC unroll 16
        for (int a = 0; a < kAcc; ++a) {
          const Vf v = Simd::loadf(wf + i + a * Wf);
#pragma GCC unroll 4
          for (int g = 0; g < kLagsAtOnce; ++g)
            acc[g][a] = Simd::addf(acc[g][a], Simd::absf(Simd::subf(v, Simd::loadf(o[g] + i + a * Wf))));
        }
      for (int g = 0; g < nl; ++g) {
        alignas(64) float lane[kDeltaLanes];
        for (int a = 0; a < kAcc; ++a) Simd::storef(lane + a * Wf, acc[g][a]);
        for (std::ptrdiff_t r = nb_full; r < nb; ++r) lane[r % kDeltaLanes] += std::abs(wf[r] - o[g][r]);
        // Folded and added pairwise in a fixed order: the same float sum for every kernel.
        for (int q = 0; q < 8; ++q) lane[q] += lane[q + 8];
        d += static_cast<double>(((lane[0] + lane[1]) + (lane[2] + lane[3])) +
                                 ((lane[4] + lane[5]) + (lane[6] + lane[7])));
      }
    }
    float* c = ring + (static_cast<std::ptrdiff_t>(cur) * n + j) * kBlock;
    for (i = 0; i < nb; ++i) c[i] = wf[i];
  }
  return d;
}

// ---- M-step: raw moments ---------------------------------------------------------------------

// Rows per sub-block of the moments: z (kz rows) and the weights of a sub-block stay in L1.
constexpr int kSub = 64;
// States per call of the fixed moment kernels (their scratch); more states go in groups.
constexpr int kMomentStates = 32;
static_assert(kSub % W == 0 && kBlock % kSub == 0, "sub-block");

// acc[state[j]][p] += sum over the sub-block of w_j z_p for j = j0 .. j0 + JT and moments p0 ..
// p0 + PT (w_j at wp[j], z_p at zp[p], whole vectors): JT x PT independent accumulators, JT + PT
// loads per JT x PT FMAs.
template <int JT, int PT>
void momentTile(const double* const* wp, const int* state, const double* const* zp, std::ptrdiff_t rows, int j0,
                int p0, int kz, double* lanes) {
  V acc[JT][PT];
  for (int j = 0; j < JT; ++j)
    for (int p = 0; p < PT; ++p) acc[j][p] = Simd::set1(0.0);
  const double* wr[JT];
  const double* zr[PT];
  for (int j = 0; j < JT; ++j) wr[j] = wp[j0 + j];
  for (int p = 0; p < PT; ++p) zr[p] = zp[p0 + p];
  for (std::ptrdiff_t r = 0; r < rows; r += W) {
    V wv[JT];
#pragma GCC unroll 8
    for (int j = 0; j < JT; ++j) wv[j] = Simd::load(wr[j] + r);
#pragma GCC unroll 8
    for (int p = 0; p < PT; ++p) {
      const V z = Simd::load(zr[p] + r);
#pragma GCC unroll 8
      for (int j = 0; j < JT; ++j) acc[j][p] = Simd::fma(wv[j], z, acc[j][p]);
    }
  }
  for (int j = 0; j < JT; ++j)
    for (int p = 0; p < PT; ++p) {
      double* dst = lanes + (static_cast<std::ptrdiff_t>(state[j0 + j]) * kz + p0 + p) * kLanes;
      Simd::store(dst, Simd::add(Simd::load(dst), acc[j][p]));
    }
}

// The tile of jt <= JT states and pt <= PT moments.
template <int JT, int PT>
void momentTileUpTo(int jt, int pt, const double* const* wp, const int* state, const double* const* zp,
                    std::ptrdiff_t rows, int j0, int p0, int kz, double* lanes) {
  if constexpr (JT > 1) {
    if (jt < JT) return momentTileUpTo<JT - 1, PT>(jt, pt, wp, state, zp, rows, j0, p0, kz, lanes);
  }
  if constexpr (PT > 1) {
    if (pt < PT) return momentTileUpTo<JT, PT - 1>(jt, pt, wp, state, zp, rows, j0, p0, kz, lanes);
  }
  momentTile<JT, PT>(wp, state, zp, rows, j0, p0, kz, lanes);
}

// True when any of the `padded` (whole vectors) weights at w (>= 0) is not 0: w < the smallest
// denormal holds only for 0 (and a NaN is "not 0", so it still reaches the sums).
inline bool anyNonZero(const double* w, std::ptrdiff_t padded) {
  const V smallest = Simd::set1(kSmallestDenormal);
  for (std::ptrdiff_t i = 0; i < padded; i += W)
    if (!Simd::allLess(Simd::load(w + i), smallest)) return true;
  return false;
}

// 1.0 in every row: z_0 (a padding row's weight is 0, so its 1 adds nothing).
struct Ones {
  alignas(64) double v[kSub];
  constexpr Ones() : v() {
    for (double& one : v) one = 1.0;
  }
};
constexpr Ones kOnes{};

// z of one sub-block's rows: zp[0] = ones, zp[1 + k] = feature k (x itself, or a zero-padded
// copy in xpad for a partial sub-block), zp[1 + M + ..] = the products x_k x_l (l <= k) in prod.
template <int kM>
void momentFeatures(const double* x, std::ptrdiff_t ld, std::ptrdiff_t rows, double* xpad, double* prod,
                    const double** zp) {
  const std::ptrdiff_t padded = (rows + W - 1) / W * W;
  zp[0] = kOnes.v;
  for (int k = 0; k < kM; ++k) {
    if (rows == kSub) {
      zp[1 + k] = x + k * ld;
    } else {
      for (std::ptrdiff_t i = 0; i < padded; i += W) Simd::store(xpad + k * kSub + i, loadRows(x + k * ld + i, rows - i));
      zp[1 + k] = xpad + k * kSub;
    }
  }
  for (int c = 0; c < kM * (kM + 1) / 2; ++c) zp[1 + kM + c] = prod + c * kSub;
  for (std::ptrdiff_t i = 0; i < padded; i += W) {
    V xv[kM];
#pragma GCC unroll 16
    for (int k = 0; k < kM; ++k) xv[k] = Simd::load(zp[1 + k] + i);
    int c = 0;
#pragma GCC unroll 16
    for (int k = 0; k < kM; ++k)
#pragma GCC unroll 16
      for (int l = 0; l <= k; ++l) Simd::store(prod + (c++) * kSub + i, Simd::mul(xv[k], xv[l]));
  }
}

template <int kM>
void momentsFixed(const double* x, std::ptrdiff_t ld, const double* w, std::ptrdiff_t ldw, int n, std::ptrdiff_t nb,
                  double* lanes, double* scratch) {
  constexpr int kz = 1 + kM + kM * (kM + 1) / 2;
  constexpr int JT = Simd::kTileStates, PT = Simd::kTileMoments;
  double* xpad = scratch;                        // kM x kSub
  double* prod = scratch + kM * kSub;            // kM (kM + 1) / 2 x kSub
  double* wpad = prod + (kz - 1 - kM) * kSub;    // n x kSub
  const double* zp[kz];
  const double* wp[kMomentStates];
  int state[kMomentStates];
  for (std::ptrdiff_t s0 = 0; s0 < nb; s0 += kSub) {
    const std::ptrdiff_t rows = nb - s0 < kSub ? nb - s0 : kSub;
    const std::ptrdiff_t padded = (rows + W - 1) / W * W;
    momentFeatures<kM>(x + s0, ld, rows, xpad, prod, zp);
    // The states with a weight in this sub-block. A state whose weights here are all 0 (the
    // E-step's negligible terms, normalise: most states away from one place's rows) would add
    // fma(0, z, acc) = acc to every accumulator, exactly (z is finite; acc is never -0, as it
    // starts at +0 and +0 + -0 = +0): it is left out, the same sums to the bit in fewer FMAs.
    int na = 0;
    for (int j = 0; j < n; ++j) {
      const double* src = w + j * ldw + s0;
      const double* row;
      if (rows == kSub) {
        row = src;
      } else {
        double* dst = wpad + j * kSub;
        for (std::ptrdiff_t i = 0; i < padded; i += W) Simd::store(dst + i, loadRows(src + i, rows - i));
        row = dst;
      }
      if (!anyNonZero(row, padded)) continue;
      wp[na] = row;
      state[na++] = j;
    }
    for (int j0 = 0; j0 < na; j0 += JT)
      for (int p0 = 0; p0 < kz; p0 += PT)
        momentTileUpTo<JT, PT>(na - j0 < JT ? na - j0 : JT, kz - p0 < PT ? kz - p0 : PT, wp, state, zp, padded, j0, p0,
                               kz, lanes);
  }
}

void momentsDynamic(const double* x, std::ptrdiff_t ld, int m, const double* w, std::ptrdiff_t ldw, int n,
                    std::ptrdiff_t nb, double* lanes) {
  const int kz = 1 + m + m * (m + 1) / 2;
  for (int j = 0; j < n; ++j) {
    const double* wj = w + j * ldw;
    double* dst = lanes + static_cast<std::ptrdiff_t>(j) * kz * kLanes;
    for (std::ptrdiff_t i = 0; i < nb; ++i) {
      const int q = static_cast<int>(i % W);
      const double wv = wj[i];
      dst[q] += wv;
      int c = 1 + m;
      for (int k = 0; k < m; ++k) {
        const double xk = x[k * ld + i];
        dst[(1 + k) * kLanes + q] += wv * xk;
        for (int l = 0; l <= k; ++l) dst[(c++) * kLanes + q] += wv * (xk * x[l * ld + i]);
      }
    }
  }
}

template <int... kMs>
struct MomentTable {
  using Fn = void (*)(const double*, std::ptrdiff_t, const double*, std::ptrdiff_t, int, std::ptrdiff_t, double*, double*);
  static constexpr int kMaxFixed = sizeof...(kMs);
  static constexpr Fn kFixed[sizeof...(kMs)] = {&momentsFixed<kMs>...};
};
using Moments = MomentTable<1, 2, 3, 4, 5, 6, 7, 8>;

void moments(const double* x, std::ptrdiff_t ld, int m, const double* w, std::ptrdiff_t ldw, int n, std::ptrdiff_t nb,
             double* lanes) {
  if (!(m >= 1 && m <= Moments::kMaxFixed)) return momentsDynamic(x, ld, m, w, ldw, n, nb, lanes);
  alignas(64) double scratch[(1 + 8 + 36 + kMomentStates) * kSub];
  const int kz = 1 + m + m * (m + 1) / 2;
  for (int j0 = 0; j0 < n; j0 += kMomentStates)
    Moments::kFixed[m - 1](x, ld, w + j0 * ldw, ldw, n - j0 < kMomentStates ? n - j0 : kMomentStates, nb,
                           lanes + static_cast<std::ptrdiff_t>(j0) * kz * kLanes, scratch);
}

// ---- M-step: conditional expectations of missing features ------------------------------------

void conditionalMean(const double* obs, int k, std::ptrdiff_t nb, const double* mu_obs, const int* mis, int nm,
                     const double* mu, const double* regression, double* fill) {
  const std::ptrdiff_t padded = (nb + W - 1) / W * W;  // obs and fill hold kBlock rows per column
  for (int b = 0; b < nm; ++b) {
    double* f = fill + mis[b] * kColumn;
    for (std::ptrdiff_t i = 0; i < padded; i += W) {
      V acc = Simd::set1(mu[mis[b]]);
      V sum = Simd::set1(0.0);
      for (int a = 0; a < k; ++a)
        sum = Simd::fma(Simd::set1(regression[b + a * nm]), Simd::sub(Simd::load(obs + a * kColumn + i), Simd::set1(mu_obs[a])), sum);
      Simd::store(f + i, Simd::add(sum, acc));
    }
  }
}

// ---- exp alone (the benchmark's exp rate) -----------------------------------------------------

void expNonPositiveArray(const double* in, double* out, std::ptrdiff_t n) {
  constexpr int kExp = 4;
  std::ptrdiff_t i = 0;
  for (; i + kExp * W <= n; i += kExp * W) {
    V x[kExp];
#pragma GCC unroll 4
    for (int q = 0; q < kExp; ++q) x[q] = Simd::max(Simd::set1(-708.0), Simd::load(in + i + q * W));
    expNonPositive<kExp>(x);
#pragma GCC unroll 4
    for (int q = 0; q < kExp; ++q) Simd::store(out + i + q * W, x[q]);
  }
  for (; i < n; i += W) {
    V x[1] = {Simd::max(Simd::set1(-708.0), loadRows(in + i, n - i))};
    expNonPositive<1>(x);
    alignas(64) double tmp[W];
    Simd::store(tmp, x[0]);
    for (std::ptrdiff_t q = 0; q < W && i + q < n; ++q) out[i + q] = tmp[q];
  }
}

const Kernels kKernels = {Simd::kName,      W, &logDensities, &normalise, &ringDelta, &moments, &conditionalMean,
                          &expNonPositiveArray};

#include "topo_em/core/em.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>

#include <Eigen/Cholesky>

#include "topo_em/core/em_kernels.h"
#include "topo_em/core/gaussian.h"

namespace topo_em {
namespace core {

namespace {

constexpr double kLog2Pi = 1.8378770664093454836;  // log(2 pi)
// Rows per block of the kernels (em_kernels.h): a block's M feature columns, N log-density
// columns and the M-step temporaries stay in L1/L2 while every state visits it.
constexpr Eigen::Index kBlock = em_kernels::kBlock;
constexpr Eigen::Index kColumn = em_kernels::kColumn;
constexpr double kNegInf = -std::numeric_limits<double>::infinity();
// A term exp(l_ij - max_j l_ij) below e^-70 = 4e-31 is set to exactly 0: it cannot change the
// row's sum (>= 1) nor any statistic visibly, and it keeps w_ij (and its float copy in the
// ring, >= 4e-31 / N) out of the subnormal range, where arithmetic is ~100x slower. The
// kernels apply it (em_kernels::kNegligibleLog).
static_assert(em_kernels::kNegligibleLog == -70.0, "see above");
// Smallest ratio of a floored covariance's eigenvalues (floorCovariance): 1e-12 keeps the
// condition number at 1e12, so Cholesky's rounding (~M eps times it, 2e-3 at M = 10) cannot
// make the rebuilt matrix indefinite. Only a floored state 1e12 times wider along one direction
// than the floor is affected: at the default floor, a variance of 1e6 data variances.
constexpr double kResolvable = 1e-12;

// Uniform in [0, 1) from the top 53 bits: the same numbers on every standard library, which
// std::uniform_real_distribution does not promise.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

bool isSpd(const Eigen::MatrixXd& r) {
  if (r.rows() != r.cols() || r.rows() == 0 || !r.allFinite()) return false;
  const double tol = 1e-12 * std::max(1.0, r.cwiseAbs().maxCoeff());
  if ((r - r.transpose()).cwiseAbs().maxCoeff() > tol) return false;
  return Eigen::LLT<Eigen::MatrixXd>(r).info() == Eigen::Success;
}

// Eigen-decomposition of a small symmetric matrix by cyclic Jacobi rotations: a = V diag(l) V^T.
// Used instead of Eigen's SelfAdjointEigenSolver, whose tridiagonalisation trips GCC 12's
// -Wmaybe-uninitialized; for the M <= ~10 of a feature space Jacobi is as fast and accurate.
bool symmetricEigen(Eigen::MatrixXd a, Eigen::VectorXd* l, Eigen::MatrixXd* v) {
  const Eigen::Index n = a.rows();
  *v = Eigen::MatrixXd::Identity(n, n);
  for (int sweep = 0; sweep < 60; ++sweep) {
    double off = 0.0;
    for (Eigen::Index p = 0; p < n; ++p)
      for (Eigen::Index q = p + 1; q < n; ++q) off += a(p, q) * a(p, q);
    if (!std::isfinite(off)) return false;
    if (off <= 1e-30 * std::max(1e-300, a.diagonal().squaredNorm())) break;
    for (Eigen::Index p = 0; p < n; ++p)
      for (Eigen::Index q = p + 1; q < n; ++q) {
        if (a(p, q) == 0.0) continue;
        const double theta = 0.5 * (a(q, q) - a(p, p)) / a(p, q);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (Eigen::Index k = 0; k < n; ++k) {  // a <- a J
          const double akp = a(k, p), akq = a(k, q);
          a(k, p) = c * akp - s * akq;
          a(k, q) = s * akp + c * akq;
        }
        for (Eigen::Index k = 0; k < n; ++k) {  // a <- J^T a
          const double apk = a(p, k), aqk = a(q, k);
          a(p, k) = c * apk - s * aqk;
          a(q, k) = s * apk + c * aqk;
        }
        for (Eigen::Index k = 0; k < n; ++k) {
          const double vkp = (*v)(k, p), vkq = (*v)(k, q);
          (*v)(k, p) = c * vkp - s * vkq;
          (*v)(k, q) = s * vkp + c * vkq;
        }
      }
  }
  *l = a.diagonal();
  return l->allFinite();
}

// One state in standardised units plus what the E-step needs of it.
struct StdState {
  double weight = 0.0;
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  Eigen::MatrixXd whiten;  // L^-1 with R = L L^T: z = L^-1 (x - mu), |z|^2 the Mahalanobis distance
  double log_const = 0.0;  // log c_j - (M log 2pi + log|R_j|) / 2
};

// State j restricted to the observed dimensions o of one missing pattern.
struct PatternState {
  Eigen::VectorXd mean;       // mu_o
  Eigen::MatrixXd whiten;     // L_oo^-1
  Eigen::MatrixXd regression; // R_mo R_oo^-1: E[x_m | x_o] = mu_m + regression (x_o - mu_o)
  Eigen::MatrixXd cond_cov;   // R_mm - R_mo R_oo^-1 R_om
  double log_const = 0.0;
};

struct Stats {
  Eigen::VectorXd mass;               // sum_i w_ij
  std::vector<Eigen::VectorXd> s1;    // sum_i w_ij x^_ij (x^ = o with missing parts filled)
  std::vector<Eigen::MatrixXd> s2;    // sum_i w_ij x^_ij x^_ij^T, lower triangle
  Eigen::MatrixXd cond_mass;          // [pattern, state]: sum of w_ij over the pattern's rows
};

// The per-block kernels (every loop over observations: log-densities, exp and normalisation,
// the delta ring, the moments, conditional expectations) are em_kernels.h's, one body compiled
// per instruction set and chosen at load time; an Engine keeps the kernels it started with.
using em_kernels::kLanes;

template <class T>
T laneSum(const T* a) {  // a[0 .. kLanes), pairwise
  return ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
}

// Everything one EM run needs, in standardised units.
class Engine {
 public:
  // complete: nc complete rows, feature k of row r at complete[k complete_stride + r], columns
  // 64-byte aligned (EmData).
  Engine(const double* complete, Eigen::Index complete_stride, Eigen::Index nc, const Eigen::MatrixXd& incomplete,
         const std::vector<std::vector<int>>& pattern_observed, const std::vector<std::size_t>& pattern_begin,
         const EmParams& params, const Eigen::VectorXd& floor_std, int num_states)
      : complete_(complete),
        complete_stride_(complete_stride),
        params_(params),
        floor_std_(floor_std),
        n_(num_states),
        m_(static_cast<int>(floor_std.size())),
        nc_(nc),
        nu_(nc + incomplete.rows()),
        kernels_(em_kernels::kernels()) {
    // Complete rows go through the general code as one more pattern (all observed) when the
    // fast path is off.
    for (std::size_t p = 0; p + 1 < pattern_begin.size(); ++p)
      groups_.push_back({incomplete.data(), incomplete.rows(), static_cast<Eigen::Index>(pattern_begin[p]),
                         static_cast<Eigen::Index>(pattern_begin[p + 1]), pattern_observed[p], {}, nc_});
    for (Group& g : groups_) {
      std::vector<bool> seen(static_cast<std::size_t>(m_), false);
      for (int k : g.observed) seen[static_cast<std::size_t>(k)] = true;
      for (int k = 0; k < m_; ++k)
        if (!seen[static_cast<std::size_t>(k)]) g.missing.push_back(k);
      g.ring_offset += g.begin;
    }
    if (!params_.use_complete_fast_path && nc_ > 0) {
      std::vector<int> all(static_cast<std::size_t>(m_));
      for (int k = 0; k < m_; ++k) all[static_cast<std::size_t>(k)] = k;
      groups_.push_back({complete_, complete_stride_, 0, nc_, all, {}, 0});
    }
    pattern_states_.assign(groups_.size(), std::vector<PatternState>(static_cast<std::size_t>(n_)));
  }

  std::vector<StdState>& states() { return states_; }

  // Factorises every state (and every pattern's observed block). A covariance that is not SPD
  // here is floored first; returns the number of such repairs.
  std::size_t prepare() {
    std::size_t repairs = 0;
    for (StdState& s : states_) {
      Eigen::LLT<Eigen::MatrixXd> llt(s.cov);
      if (llt.info() != Eigen::Success || !s.cov.allFinite()) {
        ++repairs;
        if (!s.cov.allFinite()) s.cov = Eigen::MatrixXd::Identity(m_, m_);
        floorCovariance(&s.cov, true);
        llt.compute(s.cov);
      }
      const Eigen::MatrixXd l = llt.matrixL();
      s.whiten = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(m_, m_));
      const double log_det = 2.0 * l.diagonal().array().log().sum();
      s.log_const = (s.weight > 0.0 ? std::log(s.weight) : kNegInf) - 0.5 * (m_ * kLog2Pi + log_det);
    }
    for (std::size_t g = 0; g < groups_.size(); ++g) {
      const std::vector<int>& o = groups_[g].observed;
      const std::vector<int>& mis = groups_[g].missing;
      for (int j = 0; j < n_; ++j) {
        const StdState& s = states_[static_cast<std::size_t>(j)];
        PatternState& ps = pattern_states_[g][static_cast<std::size_t>(j)];
        const Eigen::MatrixXd r_oo = s.cov(o, o);
        // A principal submatrix of an SPD matrix is SPD: this cannot fail after the loop above.
        const Eigen::LLT<Eigen::MatrixXd> llt(r_oo);
        const Eigen::MatrixXd l = llt.matrixL();
        const int k = static_cast<int>(o.size());
        ps.mean = s.mean(o);
        ps.whiten = l.triangularView<Eigen::Lower>().solve(Eigen::MatrixXd::Identity(k, k));
        const double log_det = 2.0 * l.diagonal().array().log().sum();
        ps.log_const = (s.weight > 0.0 ? std::log(s.weight) : kNegInf) - 0.5 * (k * kLog2Pi + log_det);
        if (!mis.empty()) {
          const Eigen::MatrixXd r_om = s.cov(o, mis);
          ps.regression = llt.solve(r_om).transpose();
          ps.cond_cov = s.cov(mis, mis) - ps.regression * r_om;
          ps.cond_cov = 0.5 * (ps.cond_cov + ps.cond_cov.transpose()).eval();
        } else {
          ps.regression.resize(0, k);
          ps.cond_cov.resize(0, 0);
        }
      }
    }
    means_.clear();
    whitens_.clear();
    log_consts_.clear();
    priors_.clear();
    for (const StdState& s : states_) {
      means_.push_back(s.mean.data());
      whitens_.push_back(s.whiten.data());
      log_consts_.push_back(s.log_const);
      priors_.push_back(s.weight);
    }
    pattern_means_.clear();
    pattern_whitens_.clear();
    pattern_log_consts_.clear();
    for (const std::vector<PatternState>& group : pattern_states_)
      for (const PatternState& ps : group) {
        pattern_means_.push_back(ps.mean.data());
        pattern_whitens_.push_back(ps.whiten.data());
        pattern_log_consts_.push_back(ps.log_const);
      }
    return repairs;
  }

  // One E-step over all used rows for the prepared states. Accumulates the M-step sufficient
  // statistics (if stats), delta of eqs. (11)-(12) against the ring (if iteration >= 0) and
  // writes responsibilities to resp (if given; row r of used rows goes to resp_rows[r]).
  // Returns L(S) in standardised units when resp is given (only the final E-step needs it).
  // Complete rows and each missing pattern's rows go through the same block kernels, the
  // latter with the pattern's marginal states and conditional expectations.
  double pass(int iteration, Stats* stats, Eigen::MatrixXd* resp, const std::vector<Eigen::Index>* resp_rows,
              double* delta, std::size_t* unexplained) {
    Pass ps;
    ps.iteration = iteration;
    ps.stats = stats;
    ps.resp = resp;
    ps.resp_rows = resp_rows;
    ps.unexplained = unexplained;
    // Slots of the ring: this iteration's and its lags'. delta is read only from iteration L
    // on (fit(), eq. 12), so earlier iterations only store w.
    const int window = params_.stability_window;
    ps.lags = iteration >= window ? window : 0;
    lag_slots_.resize(static_cast<std::size_t>(ps.lags));
    for (int l = 1; l <= ps.lags; ++l) lag_slots_[static_cast<std::size_t>(l - 1)] = (iteration - l) % window;
    if (iteration >= 0) ensureRing();
    buf_.resize(static_cast<std::size_t>(kColumn * n_));
    mx_.resize(kBlock);
    sum_.resize(kBlock);
    const int kz = 1 + m_ + m_ * (m_ + 1) / 2;
    if (stats) {
      lanes_.assign(static_cast<std::size_t>(kz) * static_cast<std::size_t>(n_) * kLanes, 0.0);
      stats->cond_mass = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(groups_.size()), n_);
    }
    if (params_.use_complete_fast_path && nc_ > 0) passComplete(&ps);
    for (std::size_t g = 0; g < groups_.size(); ++g) passGroup(g, &ps);
    if (stats) {
      stats->mass.resize(n_);
      stats->s1.assign(static_cast<std::size_t>(n_), Eigen::VectorXd(m_));
      stats->s2.assign(static_cast<std::size_t>(n_), Eigen::MatrixXd::Zero(m_, m_));
      for (int j = 0; j < n_; ++j) {
        const auto js = static_cast<std::size_t>(j);
        const double* a = lanes_.data() + js * static_cast<std::size_t>(kz) * kLanes;
        stats->mass[j] = laneSum(a);
        for (int k = 0; k < m_; ++k) stats->s1[js][k] = laneSum(a + (1 + k) * kLanes);
        int c = 1 + m_;
        for (int k = 0; k < m_; ++k)
          for (int l = 0; l <= k; ++l) stats->s2[js](k, l) = laneSum(a + (c++) * kLanes);
      }
    }
    if (delta) *delta = ps.delta;
    return ps.loglik;
  }

  // M-step (8)-(10) from the statistics of pass(), in place; returns the floors applied and
  // the states kept for lack of mass.
  //
  // The covariance structure (EmParams::covariance_type). EM with missing features maximises,
  // at each M-step, the expected complete-data log-likelihood under the current parameters
  // theta' (Ghahramani & Jordan 1994). With n_j = sum_i w_ij, mu_j = sum_i w_ij x^_ij / n_j (8)
  // and the expected scatter of state j about its own new mean
  //   C_j = sum_i w_ij [ (x^_ij - mu_j)(x^_ij - mu_j)^T + V_ij ],
  // where x^_ij is o_i with its missing entries m replaced by E[x_m | x_o, s_j; theta'] =
  // mu'_m + R'_mo R'_oo^-1 (x_o - mu'_o), and V_ij is 0 except for its (m, m) block, the
  // conditional covariance R'_mm - R'_mo R'_oo^-1 R'_om (both from the current, constrained
  // R'_j: the E-step is the same for every type), the covariance part of it is
  //   Q(R) = -1/2 sum_j [ n_j log|R_j| + tr(R_j^-1 C_j) ] + const,
  // and each type maximises Q over its own set of R:
  //   full:          R_j = C_j / n_j                                                  (9)
  //   diagonal:      R_j = diag(C_j) / n_j: tr(R_j^-1 C_j) = sum_k (C_j)_kk / r_jk, so each
  //                  r_jk maximises -n_j log r_jk - (C_j)_kk / r_jk alone: the diagonal of (9)
  //   tied:          R = sum_j C_j / sum_j n_j: d/dR of -1/2 [(sum_j n_j) log|R| + tr(R^-1
  //                  sum_j C_j)] = 0, the responsibility-weighted pooled scatter, each state's
  //                  about its own mean, the conditional covariances of missing entries included
  //   tied_diagonal: R = diag(sum_j C_j) / sum_j n_j
  // (sum_j over the states re-estimated this step; one kept for lack of mass, n_j <
  // min_state_mass, adds nothing.) The weights (10) and means (8) do not depend on R, so they
  // are the same for every type. The resolution floor R >= F then applies to the constrained
  // R as it does to a full one (floorCovariance); for a diagonal R it is r_k >= f_k^2 per
  // feature, which keeps R diagonal (and is the maximiser of Q under that bound, Q being
  // unimodal in each r_k). A tied R is floored once and shared.
  void mStep(const Stats& st, std::size_t* floors, std::size_t* empty) {
    const bool tied = isTied();
    const bool diagonal = isDiagonal();
    const double total = st.mass.sum();
    Eigen::MatrixXd pooled = Eigen::MatrixXd::Zero(m_, m_);  // sum_j C_j, lower triangle
    double pooled_mass = 0.0;                                 // sum_j n_j
    for (int j = 0; j < n_; ++j) {
      StdState& s = states_[static_cast<std::size_t>(j)];
      const double mass = st.mass[j];
      s.weight = total > 0.0 ? mass / total : 1.0 / n_;  // (10) with lambda = t
      if (!(mass >= params_.min_state_mass) || mass <= 0.0) {
        ++*empty;
        continue;
      }
      const Eigen::VectorXd mean = st.s1[static_cast<std::size_t>(j)] / mass;  // (8)
      Eigen::MatrixXd scatter = st.s2[static_cast<std::size_t>(j)];
      for (std::size_t g = 0; g < groups_.size(); ++g) {
        const double cm = st.cond_mass(static_cast<Eigen::Index>(g), j);
        if (groups_[g].missing.empty() || cm == 0.0) continue;
        const std::vector<int>& mis = groups_[g].missing;
        const Eigen::MatrixXd& c = pattern_states_[g][static_cast<std::size_t>(j)].cond_cov;
        for (std::size_t a = 0; a < mis.size(); ++a)
          for (std::size_t b = 0; b <= a; ++b) {
            const int hi = std::max(mis[a], mis[b]), lo = std::min(mis[a], mis[b]);
            scatter(hi, lo) += cm * c(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b));
          }
      }
      // (9) as S2 / n - mu mu^T. The data are standardised and R >= F (the floor), so the
      // cancellation costs at most ~eps |x|^2 / floor^2 relative: 1e-9 for a place 3 standard
      // deviations of the data off-centre at the default floor; a non-SPD result is floored.
      Eigen::MatrixXd r(m_, m_);
      for (int a = 0; a < m_; ++a)
        for (int b = 0; b <= a; ++b) r(a, b) = r(b, a) = scatter(a, b) / mass - mean[a] * mean[b];
      if (!r.allFinite() || !mean.allFinite()) {
        ++*empty;
        continue;
      }
      s.mean = mean;
      if (tied) {  // C_j = n_j R_j (full), pooled below
        for (int a = 0; a < m_; ++a)
          for (int b = 0; b <= a; ++b) pooled(a, b) += scatter(a, b) - mass * mean[a] * mean[b];
        pooled_mass += mass;
        continue;
      }
      if (diagonal) r = Eigen::MatrixXd(r.diagonal().asDiagonal());
      s.cov = r;
      if (floorCovariance(&s.cov, false)) ++*floors;
    }
    if (tied && pooled_mass > 0.0) {
      Eigen::MatrixXd r(m_, m_);
      for (int a = 0; a < m_; ++a)
        for (int b = 0; b <= a; ++b) r(a, b) = r(b, a) = (diagonal && a != b) ? 0.0 : pooled(a, b) / pooled_mass;
      if (!r.allFinite()) return;  // every state keeps the shared R it had
      if (floorCovariance(&r, false)) ++*floors;
      for (StdState& s : states_) s.cov = r;
    }
  }

  bool isTied() const {
    return params_.covariance_type == CovarianceType::Tied || params_.covariance_type == CovarianceType::TiedDiagonal;
  }
  bool isDiagonal() const {
    return params_.covariance_type == CovarianceType::Diagonal ||
           params_.covariance_type == CovarianceType::TiedDiagonal;
  }

  // Projects initial states onto the covariance structure (EmParams::covariance_type), so that
  // the first E-step already uses constrained parameters: diagonal keeps each R_j's diagonal,
  // tied gives every state the c_j-weighted mean sum_j c_j R_j (the weights sum to 1).
  void constrainInitial() {
    if (isTied()) {
      Eigen::MatrixXd r = Eigen::MatrixXd::Zero(m_, m_);
      for (const StdState& s : states_) r += s.weight * s.cov;
      r = 0.5 * (r + r.transpose()).eval();
      for (StdState& s : states_) s.cov = r;
    }
    if (isDiagonal())
      for (StdState& s : states_) s.cov = Eigen::MatrixXd(s.cov.diagonal().asDiagonal());
  }

  // Makes R >= F (Loewner) with F = diag(floor_std^2): when R - F is not positive definite,
  // the eigenvalues of F^-1/2 R F^-1/2 below 1 are raised to 1, and to kResolvable times the
  // largest: R is rebuilt from them, and an eigenvalue below ~M eps of the largest would be lost
  // in that rounding (a state of variance 2e4 along one direction and 1e-19 across, with the
  // floor at 1e-12, came out of the rebuild not positive definite and its Cholesky factor was
  // used anyway). Returns whether R changed.
  bool floorCovariance(Eigen::MatrixXd* r, bool force) const {
    if (!force && !isDiagonal() && r->rows() <= kSmall) {
      // The usual case of every M-step (R - F positive definite: nothing to do) without the heap:
      // for a small fit (a re-fit of a few thousand observations) three allocations per state
      // and iteration cost more than the check. The same factorisation (Eigen's LLT is unblocked
      // below 32 rows whatever the storage), so the same answer.
      using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kSmall, kSmall>;
      Small shifted = *r;
      shifted.diagonal() -= floor_std_.array().square().matrix();
      if (Eigen::LLT<Small>(shifted).info() == Eigen::Success) return false;
      force = true;  // not positive definite: the rebuild below, as without the shortcut
    }
    const Eigen::VectorXd f2 = floor_std_.array().square();
    if (isDiagonal()) {
      // R diagonal: R - F is positive definite iff every r_k > f_k^2, and raising the
      // eigenvalues r_k / f_k^2 of F^-1/2 R F^-1/2 is raising each r_k: no rebuild (which
      // would only round), the off-diagonal entries stay exactly 0.
      const Eigen::VectorXd d = r->diagonal();
      Eigen::VectorXd lambda = d.cwiseQuotient(f2);
      const bool usable = lambda.allFinite();
      if (!force && usable && (lambda.array() > 1.0).all() && (*r - Eigen::MatrixXd(d.asDiagonal())).isZero(0.0))
        return false;
      if (!usable) lambda.setOnes();
      lambda = lambda.cwiseMax(std::max(1.0, kResolvable * lambda.maxCoeff()));
      *r = lambda.cwiseProduct(f2).asDiagonal();
      return true;
    }
    if (!force) {
      Eigen::MatrixXd shifted = *r;
      shifted.diagonal() -= f2;
      if (Eigen::LLT<Eigen::MatrixXd>(shifted).info() == Eigen::Success) return false;
    }
    const Eigen::VectorXd inv = floor_std_.cwiseInverse();
    Eigen::MatrixXd whitened = inv.asDiagonal() * (*r) * inv.asDiagonal();
    whitened = 0.5 * (whitened + whitened.transpose()).eval();
    Eigen::VectorXd lambda;
    Eigen::MatrixXd vectors;
    if (!symmetricEigen(whitened, &lambda, &vectors)) {
      *r = f2.asDiagonal();
      return true;
    }
    lambda = lambda.cwiseMax(std::max(1.0, kResolvable * lambda.maxCoeff()));
    whitened = vectors * lambda.asDiagonal() * vectors.transpose();
    *r = floor_std_.asDiagonal() * whitened * floor_std_.asDiagonal();
    *r = 0.5 * (*r + r->transpose()).eval();
    return true;
  }

 private:
  struct Group {
    const double* data;   // feature k of data row r at data[k stride + r]
    Eigen::Index stride;
    Eigen::Index begin, end;
    std::vector<int> observed;
    std::vector<int> missing;
    Eigen::Index ring_offset;  // used-row index of data row `begin`
  };

  // The ring of the last L responsibility matrices, in float, laid out per block of kBlock
  // used rows: [block][slot][state][row in block], so that one block's L x N columns are one
  // contiguous stream (the ring is the largest array EM touches: L t N floats).
  void ensureRing() {
    const std::size_t blocks = static_cast<std::size_t>((nu_ + kBlock - 1) / kBlock);
    const std::size_t size = blocks * static_cast<std::size_t>(params_.stability_window) *
                             static_cast<std::size_t>(n_) * static_cast<std::size_t>(kBlock);
    // Not zeroed: a slot is written (iteration k) before it is read (iteration k + 1 .. k + L).
    if (ring_size_ != size) {
      ring_.reset(em_kernels::AlignedAllocator<float>().allocate(size));
      ring_size_ = size;
    }
  }

  // Start of the ring block holding used row r (its [slot][state][row] floats, see ringBlock).
  float* ringBlockOf(Eigen::Index r) {
    return ring_.get() + (r / kBlock) * params_.stability_window * n_ * kBlock;
  }

  // What one pass() is doing, shared by its blocks.
  struct Pass {
    int iteration = -1;
    int lags = 0;
    Stats* stats = nullptr;
    Eigen::MatrixXd* resp = nullptr;
    const std::vector<Eigen::Index>* resp_rows = nullptr;
    std::size_t* unexplained = nullptr;
    double delta = 0.0;
    double loglik = 0.0;
  };

  // The ring block after the one holding used row u (null if none), for the kernels to prefetch
  // while u's block is computed, and its size.
  const float* nextRing(const Pass& ps, Eigen::Index u) {
    const Eigen::Index next = (u / kBlock + 1) * kBlock;
    return ps.iteration >= 0 && next < nu_ ? ringBlockOf(next) : nullptr;
  }
  std::ptrdiff_t ringBlockBytes() const {
    return static_cast<std::ptrdiff_t>(sizeof(float)) * params_.stability_window * n_ * kBlock;
  }

  // E-step (7) for nb used rows u0 .. u0 + nb (inside one ring block) whose log-densities
  // log c_j + log N_j and their row maxima are in buf_ and mx_: responsibilities in place,
  // L(S), delta and w(k) in the ring, responsibilities out.
  void eStepBlock(Pass* ps, Eigen::Index u0, Eigen::Index nb) {
    double* l = buf_.data();
    // A row whose every log-density is -inf (no state can explain it) is given the prior c_j
    // and no L(S) term, by the kernel: the whole E-step is dispatched code.
    *ps->unexplained += static_cast<std::size_t>(kernels_.normalise(l, n_, nb, mx_.data(), sum_.data(), priors_.data()));
    // L(S) only where it is reported: the stopping rule is delta, not the likelihood.
    if (ps->resp) {
      const Eigen::Map<const Eigen::ArrayXd> mx(mx_.data(), nb), sum(sum_.data(), nb);
      ps->loglik += (mx + sum.log()).sum();
    }
    if (ps->iteration >= 0)
      ps->delta += kernels_.ring_delta(l, n_, nb, ringBlockOf(u0) + u0 % kBlock, ps->iteration % params_.stability_window,
                                       lag_slots_.data(), ps->lags);
    if (ps->resp)
      for (int j = 0; j < n_; ++j)
        for (Eigen::Index i = 0; i < nb; ++i) {
          const Eigen::Index row = (*ps->resp_rows)[static_cast<std::size_t>(u0 + i)];
          (*ps->resp)(row, j) = buf_[static_cast<std::size_t>(j * kColumn + i)];
        }
  }

  // The complete rows (used rows 0 .. nc), in ring blocks, straight from complete_.
  void passComplete(Pass* ps) {
    const double* x0 = complete_;
    for (Eigen::Index r0 = 0; r0 < nc_; r0 += kBlock) {
      const Eigen::Index nb = std::min(kBlock, nc_ - r0);
      kernels_.log_densities(x0 + r0, complete_stride_, nb, m_, n_, means_.data(), whitens_.data(), log_consts_.data(),
                             buf_.data(), mx_.data(), nextRing(*ps, r0), ringBlockBytes());
      eStepBlock(ps, r0, nb);
      if (ps->stats) kernels_.moments(x0 + r0, complete_stride_, m_, buf_.data(), kColumn, n_, nb, lanes_.data());
    }
  }

  // The rows of group g (one missing pattern, or every complete row when the fast path is off)
  // in pieces that stay inside one ring block: the E-step with each state's marginal over the
  // observed features (the paper's "empty set" dropped), the M-step with the missing features
  // by their conditional expectation under each state (whose conditional covariance mStep adds).
  void passGroup(std::size_t g, Pass* ps) {
    const Group& grp = groups_[g];
    const std::vector<int>& o = grp.observed;
    const std::vector<int>& mis = grp.missing;
    const int k = static_cast<int>(o.size());
    const int nm = static_cast<int>(mis.size());
    const std::vector<PatternState>& pst = pattern_states_[g];
    const int kz = 1 + m_ + m_ * (m_ + 1) / 2;
    obs_.resize(static_cast<std::size_t>(k * kColumn));
    if (ps->stats && nm > 0) fill_.resize(static_cast<std::size_t>(m_ * kColumn));
    const Eigen::Index rows = grp.end - grp.begin;
    for (Eigen::Index done = 0; done < rows;) {
      const Eigen::Index u0 = grp.ring_offset + done;
      const Eigen::Index nb = std::min(rows - done, kBlock - u0 % kBlock);
      const Eigen::Index r0 = grp.begin + done;
      for (int a = 0; a < k; ++a)
        std::copy_n(grp.data + o[static_cast<std::size_t>(a)] * grp.stride + r0, nb, obs_.data() + a * kColumn);
      const std::size_t gs = g * static_cast<std::size_t>(n_);
      kernels_.log_densities(obs_.data(), kColumn, nb, k, n_, pattern_means_.data() + gs, pattern_whitens_.data() + gs,
                             pattern_log_consts_.data() + gs, buf_.data(), mx_.data(), nextRing(*ps, u0),
                             ringBlockBytes());
      eStepBlock(ps, u0, nb);
      if (ps->stats) {
        if (nm == 0) {  // o = 0 .. M-1: obs_ is the block in feature order
          kernels_.moments(obs_.data(), kColumn, m_, buf_.data(), kColumn, n_, nb, lanes_.data());
        } else {
          for (int a = 0; a < k; ++a)
            std::copy_n(obs_.data() + a * kColumn, nb, fill_.data() + o[static_cast<std::size_t>(a)] * kColumn);
          for (int j = 0; j < n_; ++j) {
            const PatternState& pj = pst[static_cast<std::size_t>(j)];
            kernels_.conditional_mean(obs_.data(), k, nb, pj.mean.data(), mis.data(), nm,
                                      states_[static_cast<std::size_t>(j)].mean.data(), pj.regression.data(),
                                      fill_.data());
            const double* wj = buf_.data() + j * kColumn;
            kernels_.moments(fill_.data(), kColumn, m_, wj, kColumn, 1, nb,
                             lanes_.data() + static_cast<std::size_t>(j) * static_cast<std::size_t>(kz) * kLanes);
            ps->stats->cond_mass(static_cast<Eigen::Index>(g), j) += Eigen::Map<const Eigen::ArrayXd>(wj, nb).sum();
          }
        }
      }
      done += nb;
    }
  }

  const double* complete_;
  Eigen::Index complete_stride_;
  const EmParams& params_;
  Eigen::VectorXd floor_std_;
  static constexpr int kSmall = 8;  // features held on the stack by floorCovariance's check
  int n_, m_;
  Eigen::Index nc_, nu_;
  std::vector<Group> groups_;
  std::vector<StdState> states_;
  std::vector<std::vector<PatternState>> pattern_states_;
  // Every array the kernels stream is 64-byte aligned (em_kernels::kAlignment: the portable
  // build's Eigen aligns to 16).
  struct AlignedDelete {
    void operator()(float* p) const { em_kernels::AlignedAllocator<float>().deallocate(p, 0); }
  };
  std::unique_ptr<float[], AlignedDelete> ring_;  // not zeroed (ensureRing)
  std::size_t ring_size_ = 0;
  // kColumn x N, column-major (rows kBlock ..: padding): log-densities, then responsibilities of a block
  em_kernels::AlignedVector<double> buf_;
  em_kernels::AlignedVector<double> mx_, sum_;
  // The kernels' view of the prepared states: per state (complete rows) and per group and
  // state (group g's state j at g N + j) pointers to mu, L^-1 and log c - ...
  std::vector<const double*> means_, whitens_, pattern_means_, pattern_whitens_;
  std::vector<double> log_consts_, pattern_log_consts_;
  std::vector<double> priors_;  // c_j: an unexplained row's responsibilities
  em_kernels::AlignedVector<double> lanes_;  // momentsBlock's partial sums: [state][moment][lane]
  std::vector<int> lag_slots_;
  em_kernels::AlignedVector<double> obs_, fill_;  // a group block's observed features / filled-in rows, stride kColumn
  const em_kernels::Kernels& kernels_;  // one fit, one set of kernels
};

}  // namespace

bool usableFeatureBounds(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, Eigen::Index m) {
  if (lower.size() != m || upper.size() != m) return false;
  for (Eigen::Index k = 0; k < m; ++k)
    if (!(std::abs(lower[k]) <= kMaxFeatureMagnitude && std::abs(upper[k]) <= kMaxFeatureMagnitude &&
          upper[k] - lower[k] >= kMinFeatureSpan))
      return false;
  return true;
}

std::string EmParams::validate() const {
  std::ostringstream err;
  if (max_iterations < 1) err << "max_iterations must be >= 1; ";
  if (stability_window < 1) err << "stability_window (L) must be >= 1; ";
  if (!(delta_threshold >= 0.0) || !std::isfinite(delta_threshold)) err << "delta_threshold must be finite and >= 0; ";
  if (feature_resolution.size() > 0 && !(feature_resolution.array() > 0.0).all())
    err << "feature_resolution entries must be > 0; ";
  if (feature_resolution.size() > 0 && !(feature_resolution.array() <= kMaxFeatureMagnitude).all())
    err << "feature_resolution entries must be finite and <= " << kMaxFeatureMagnitude << "; ";
  // Both bounds are derived in em.h (kMinResolutionFraction): below, the floor is lost in
  // rounding (2.2e-308 gave a covariance of exactly 0); above, a state is wider than the data.
  if (!(resolution_fraction >= kMinResolutionFraction && resolution_fraction <= kMaxResolutionFraction))
    err << "resolution_fraction must be in [" << kMinResolutionFraction << ", " << kMaxResolutionFraction << "]; ";
  if (!(min_state_mass >= 0.0) || !std::isfinite(min_state_mass)) err << "min_state_mass must be finite and >= 0; ";
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

std::string Mixture::validate() const {
  std::ostringstream err;
  const Eigen::Index n = static_cast<Eigen::Index>(means.size());
  const Eigen::Index m = dimension();
  if (weights.size() != n) err << "weights has " << weights.size() << " entries, means " << n << "; ";
  if (static_cast<Eigen::Index>(covariances.size()) != n)
    err << "covariances has " << covariances.size() << " entries, means " << n << "; ";
  if (weights.size() == n && n > 0) {
    if (!weights.allFinite() || (weights.array() < 0.0).any()) err << "weights must be finite and >= 0; ";
    else if (std::abs(weights.sum() - 1.0) > 1e-9) err << "weights sum to " << weights.sum() << "; ";
  }
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto js = static_cast<std::size_t>(j);
    if (means[js].size() != m || !means[js].allFinite()) err << "mean " << j << " has wrong size or is not finite; ";
    if (js < covariances.size() && (covariances[js].rows() != m || !isSpd(covariances[js])))
      err << "covariance " << j << " is not an SPD " << m << "x" << m << " matrix; ";
  }
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

EmData::EmData(const Eigen::MatrixXd& observations, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper)
    : rows_(observations.rows()) {
  const Eigen::Index t = observations.rows();
  const int m = static_cast<int>(observations.cols());
  const bool bounds_ok = usableFeatureBounds(lower, upper, m);
  // Classify values: NaN is missing; +-Inf and finite values outside the usable range (em.h)
  // are treated as missing and counted. `used` is the one test every pass below applies.
  auto used = [&](double v, int k) {
    return std::isfinite(v) && inUsableRange(v, bounds_ok, bounds_ok ? lower[k] : 0.0, bounds_ok ? upper[k] : 0.0);
  };
  std::vector<int> observed_count(static_cast<std::size_t>(t), 0);
  for (Eigen::Index i = 0; i < t; ++i)
    for (int k = 0; k < m; ++k) {
      const double v = observations(i, k);
      if (used(v, k)) ++observed_count[static_cast<std::size_t>(i)];
      else if (std::isfinite(v)) ++out_of_range_values_;
      else if (!isMissing(v)) ++non_finite_values_;
    }
  // Per-feature mean and standard deviation of the observed values of usable rows (two passes).
  // No overflow: |v| <= kMaxFeatureMagnitude = 1e100, so the sums stay below 4e200 t.
  center_ = Eigen::VectorXd::Zero(m);
  scale_ = Eigen::VectorXd::Ones(m);
  for (int k = 0; k < m; ++k) {
    double sum = 0.0;
    std::size_t cnt = 0;
    for (Eigen::Index i = 0; i < t; ++i)
      if (used(observations(i, k), k)) {
        sum += observations(i, k);
        ++cnt;
      }
    const double half_width = bounds_ok ? 0.5 * (upper[k] - lower[k]) : 1.0;
    if (cnt == 0) {
      center_[k] = bounds_ok ? 0.5 * (upper[k] + lower[k]) : 0.0;
      scale_[k] = half_width;
      continue;
    }
    const double mean = sum / static_cast<double>(cnt);
    double ss = 0.0;
    for (Eigen::Index i = 0; i < t; ++i)
      if (used(observations(i, k), k)) ss += (observations(i, k) - mean) * (observations(i, k) - mean);
    const double sd = std::sqrt(ss / static_cast<double>(cnt));
    center_[k] = mean;
    // Constant (to rounding) values carry no scale of their own: use the sensor's.
    scale_[k] = (std::isfinite(sd) && sd > 1e-12 * std::max(std::abs(mean), half_width)) ? sd : half_width;
  }
  // Split and standardise.
  std::size_t nc = 0;
  std::map<std::vector<int>, std::vector<Eigen::Index>> patterns;  // ordered: deterministic
  for (Eigen::Index i = 0; i < t; ++i) {
    const int cnt = observed_count[static_cast<std::size_t>(i)];
    if (cnt == 0) {
      dropped_rows_.push_back(i);
    } else if (cnt == m) {
      ++nc;
    } else {
      std::vector<int> obs;
      for (int k = 0; k < m; ++k)
        if (used(observations(i, k), k)) obs.push_back(k);
      patterns[obs].push_back(i);
      missing_values_ += static_cast<std::size_t>(m - cnt);
    }
  }
  complete_stride_ = em_kernels::alignedStride<double>(static_cast<Eigen::Index>(nc));
  complete_.assign(static_cast<std::size_t>(complete_stride_ * m), 0.0);
  Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>> complete(complete_.data(), static_cast<Eigen::Index>(nc), m,
                                                                Eigen::OuterStride<>(complete_stride_));
  complete_rows_.reserve(nc);
  for (Eigen::Index i = 0; i < t; ++i)
    if (observed_count[static_cast<std::size_t>(i)] == m) {
      const Eigen::Index r = static_cast<Eigen::Index>(complete_rows_.size());
      complete.row(r) = (observations.row(i).transpose() - center_).cwiseQuotient(scale_).transpose();
      complete_rows_.push_back(i);
    }
  std::size_t ni = 0;
  for (const auto& kv : patterns) ni += kv.second.size();
  incomplete_.resize(static_cast<Eigen::Index>(ni), m);
  pattern_begin_.push_back(0);
  for (const auto& kv : patterns) {
    pattern_observed_.push_back(kv.first);
    for (Eigen::Index i : kv.second) {
      const Eigen::Index r = static_cast<Eigen::Index>(incomplete_rows_.size());
      for (int k = 0; k < m; ++k) {
        const double v = observations(i, k);
        incomplete_(r, k) = used(v, k) ? (v - center_[k]) / scale_[k] : std::numeric_limits<double>::quiet_NaN();
      }
      incomplete_rows_.push_back(i);
    }
    pattern_begin_.push_back(incomplete_rows_.size());
  }
  const Eigen::VectorXd log_scale = scale_.array().log();
  log_scale_total_ = static_cast<double>(nc) * log_scale.sum();
  for (std::size_t p = 0; p < pattern_observed_.size(); ++p) {
    double per_row = 0.0;
    for (int k : pattern_observed_[p]) per_row += log_scale[k];
    log_scale_total_ += per_row * static_cast<double>(pattern_begin_[p + 1] - pattern_begin_[p]);
  }
}

ExpectationMaximization::ExpectationMaximization(EmParams params) : params_(std::move(params)) {}

Mixture ExpectationMaximization::paperInitialisation(int num_states, const Eigen::VectorXd& lower,
                                                     const Eigen::VectorXd& upper, const EmData& data,
                                                     std::uint64_t seed) {
  Mixture mix;
  const int m = data.dimension();
  if (num_states < 1) return mix;
  std::mt19937_64 rng(seed);
  const bool bounds_ok = usableFeatureBounds(lower, upper, m);
  // Without usable sensor bounds the box is the data's centre +- 2 scales.
  const Eigen::VectorXd lo = bounds_ok ? lower : Eigen::VectorXd(data.center() - 2.0 * data.scale());
  const Eigen::VectorXd hi = bounds_ok ? upper : Eigen::VectorXd(data.center() + 2.0 * data.scale());
  mix.weights = Eigen::VectorXd::Constant(num_states, 1.0 / num_states);
  for (int j = 0; j < num_states; ++j) {
    Eigen::VectorXd mu(m);
    for (int k = 0; k < m; ++k) mu[k] = lo[k] + (hi[k] - lo[k]) * uniform01(rng);
    mix.means.push_back(mu);
    // R = I in standardised units.
    mix.covariances.push_back(data.scale().array().square().matrix().asDiagonal());
  }
  return mix;
}

namespace {

// Floor standard deviations in standardised units (see EmParams::feature_resolution), in
// [resolution_fraction, kMaxResolutionFraction]: a feature_resolution of 1e100 over a scale of
// 1e-12 would otherwise square to +Inf (kMinResolutionFraction in em.h for the lower end).
Eigen::VectorXd floorStd(const EmParams& p, const EmData& data) {
  const int m = data.dimension();
  Eigen::VectorXd f = Eigen::VectorXd::Constant(m, p.resolution_fraction);
  if (p.feature_resolution.size() == m)
    f = f.cwiseMax(p.feature_resolution.cwiseQuotient(data.scale())).cwiseMin(kMaxResolutionFraction);
  return f;
}

// The initial mixture in standardised units, repaired where unusable (counted).
std::vector<StdState> toStandard(const Mixture& mix, const EmData& data, std::size_t* fixes) {
  const int n = mix.numStates();
  const int m = data.dimension();
  std::vector<StdState> out(static_cast<std::size_t>(n));
  Eigen::VectorXd w = mix.weights.size() == n ? mix.weights : Eigen::VectorXd::Constant(n, 1.0 / n);
  if (mix.weights.size() != n) ++*fixes;
  for (int j = 0; j < n; ++j)
    if (!std::isfinite(w[j]) || w[j] < 0.0) {
      w[j] = 0.0;
      ++*fixes;
    }
  if (!(w.sum() > 0.0)) {
    w.setConstant(1.0 / n);
    ++*fixes;
  }
  w /= w.sum();
  const Eigen::VectorXd inv = data.scale().cwiseInverse();
  for (int j = 0; j < n; ++j) {
    const auto js = static_cast<std::size_t>(j);
    StdState& s = out[js];
    s.weight = w[j];
    if (mix.means[js].size() == m && mix.means[js].allFinite()) {
      s.mean = (mix.means[js] - data.center()).cwiseProduct(inv);
    } else {
      s.mean = Eigen::VectorXd::Zero(m);
      ++*fixes;
    }
    if (js < mix.covariances.size() && mix.covariances[js].rows() == m && mix.covariances[js].cols() == m &&
        mix.covariances[js].allFinite()) {
      s.cov = inv.asDiagonal() * mix.covariances[js] * inv.asDiagonal();
      s.cov = 0.5 * (s.cov + s.cov.transpose()).eval();
      if (Eigen::LLT<Eigen::MatrixXd>(s.cov).info() != Eigen::Success) {
        s.cov = Eigen::MatrixXd::Identity(m, m);
        ++*fixes;
      }
    } else {
      s.cov = Eigen::MatrixXd::Identity(m, m);
      ++*fixes;
    }
  }
  return out;
}

Mixture fromStandard(const std::vector<StdState>& st, const EmData& data) {
  Mixture mix;
  const int n = static_cast<int>(st.size());
  mix.weights.resize(n);
  for (int j = 0; j < n; ++j) {
    const StdState& s = st[static_cast<std::size_t>(j)];
    mix.weights[j] = s.weight;
    mix.means.push_back(data.center() + s.mean.cwiseProduct(data.scale()));
    Eigen::MatrixXd r = data.scale().asDiagonal() * s.cov * data.scale().asDiagonal();
    mix.covariances.push_back(0.5 * (r + r.transpose()));
  }
  return mix;
}

}  // namespace

EmResult ExpectationMaximization::fit(const EmData& data, const Mixture& initial) const {
  EmResult res;
  res.mixture = initial;
  EmReport& rep = res.report;
  rep.observations = data.usedRows();
  rep.incomplete_observations = data.incompleteRows();
  rep.missing_values = data.missingValues();
  rep.dropped_observations = data.droppedRows();
  rep.non_finite_values = data.nonFiniteValues();
  rep.out_of_range_values = data.outOfRangeValues();
  const int n = initial.numStates();
  const int m = data.dimension();
  if (n == 0 || m == 0 || static_cast<int>(initial.means.size()) != n || !params_.validate().empty()) return res;
  for (const Eigen::VectorXd& mu : initial.means)
    if (mu.size() != m) return res;

  Engine engine(data.complete_.data(), data.complete_stride_, static_cast<Eigen::Index>(data.complete_rows_.size()),
                data.incomplete_, data.pattern_observed_, data.pattern_begin_, params_, floorStd(params_, data), n);
  engine.states() = toStandard(initial, data, &rep.invalid_initial_fixes);
  engine.constrainInitial();
  for (StdState& s : engine.states())
    if (engine.floorCovariance(&s.cov, false)) ++rep.covariance_floors;
  const double t = static_cast<double>(data.usedRows());
  if (data.usedRows() > 0) {
    Stats stats;
    for (int k = 0; k < params_.max_iterations; ++k) {
      rep.invalid_initial_fixes += engine.prepare();
      double delta = 0.0;
      engine.pass(k, &stats, nullptr, nullptr, &delta, &rep.unexplained_observations);
      engine.mStep(stats, &rep.covariance_floors, &rep.empty_state_updates);
      rep.iterations = k + 1;
      if (k >= params_.stability_window) {
        rep.delta = delta;
        if (delta < params_.delta_threshold * t) {  // (12): "lower than" Delta_delta
          rep.converged = true;
          break;
        }
      }
    }
    rep.hit_iteration_cap = !rep.converged;
  }
  // Final E-step: responsibilities and L(S) of the returned mixture.
  rep.invalid_initial_fixes += engine.prepare();
  res.responsibilities.resize(data.rows(), n);
  std::vector<Eigen::Index> rows = data.complete_rows_;
  rows.insert(rows.end(), data.incomplete_rows_.begin(), data.incomplete_rows_.end());
  const double ll = engine.pass(-1, nullptr, &res.responsibilities, &rows, nullptr, &rep.unexplained_observations);
  rep.log_likelihood = ll - data.log_scale_total_;
  res.mixture = fromStandard(engine.states(), data);
  for (Eigen::Index i : data.dropped_rows_) res.responsibilities.row(i) = res.mixture.weights.transpose();
  return res;
}

Eigen::MatrixXd ExpectationMaximization::responsibilities(const EmData& data, const Mixture& mixture,
                                                          double* log_likelihood) const {
  const int n = mixture.numStates();
  const int m = data.dimension();
  Eigen::MatrixXd resp = Eigen::MatrixXd::Zero(data.rows(), n);
  if (log_likelihood) *log_likelihood = 0.0;
  if (n == 0 || m == 0 || !params_.validate().empty()) return resp;
  for (const Eigen::VectorXd& mu : mixture.means)
    if (mu.size() != m) return resp;
  Engine engine(data.complete_.data(), data.complete_stride_, static_cast<Eigen::Index>(data.complete_rows_.size()),
                data.incomplete_, data.pattern_observed_, data.pattern_begin_, params_, floorStd(params_, data), n);
  std::size_t fixes = 0, unexplained = 0;
  engine.states() = toStandard(mixture, data, &fixes);
  engine.prepare();
  std::vector<Eigen::Index> rows = data.complete_rows_;
  rows.insert(rows.end(), data.incomplete_rows_.begin(), data.incomplete_rows_.end());
  const double ll = engine.pass(-1, nullptr, &resp, &rows, nullptr, &unexplained);
  if (log_likelihood) *log_likelihood = ll - data.log_scale_total_;
  Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
  for (int j = 0; j < n; ++j) w[j] = engine.states()[static_cast<std::size_t>(j)].weight;
  for (Eigen::Index i : data.dropped_rows_) resp.row(i) = w.transpose();
  return resp;
}

Eigen::VectorXd ExpectationMaximization::responsibilities(const Mixture& mixture, const Eigen::VectorXd& observation) {
  const int n = mixture.numStates();
  Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
  if (n == 0 || mixture.weights.size() != n) return w;
  const Eigen::Index m = mixture.dimension();
  Eigen::VectorXd prior = mixture.weights.cwiseMax(0.0);
  if (!prior.allFinite() || !(prior.sum() > 0.0)) prior.setConstant(1.0 / n);
  prior /= prior.sum();
  if (observation.size() != m) return prior;
  // The values EmData would use (no bounds known here: the magnitude limit only).
  Eigen::VectorXd o = observation;
  for (Eigen::Index k = 0; k < m; ++k)
    if (!std::isfinite(o[k]) || !inUsableRange(o[k], false, 0.0, 0.0)) o[k] = std::numeric_limits<double>::quiet_NaN();
  if (countObserved(o) == 0) return prior;
  Eigen::VectorXd logpdf(n);
  for (int j = 0; j < n; ++j) {
    const Gaussian g(mixture.means[static_cast<std::size_t>(j)], mixture.covariances[static_cast<std::size_t>(j)]);
    logpdf[j] = (g.ok() && prior[j] > 0.0) ? g.logPdf(o) : kNegInf;
    // A Mahalanobis distance beyond the double range can come out NaN (Inf - Inf in the
    // triangular solve): the density is 0 all the same.
    if (std::isnan(logpdf[j])) logpdf[j] = kNegInf;
  }
  const double best = logpdf.maxCoeff();
  if (!std::isfinite(best)) return prior;
  // (7), normalised by the sum after subtracting the largest term, as the E-step kernels do.
  // exp(logp - logSumExp(logp)) is not normalised: for an observation 1e43 away the
  // log-densities are ~-4e83, logSumExp absorbs log 2 in rounding, and two states got w = 1
  // each. The log-densities' own maximum goes first, so that log c_j is not absorbed in them
  // either (states equally far from o then get exactly their prior c_j).
  const Eigen::ArrayXd logp = prior.array().log() + (logpdf.array() - best);
  const Eigen::VectorXd e = (logp - logp.maxCoeff()).exp().matrix();
  return e / e.sum();
}

Eigen::VectorXd paperEntropy(const Eigen::MatrixXd& responsibilities) {
  Eigen::VectorXd h = Eigen::VectorXd::Zero(responsibilities.cols());
  for (Eigen::Index j = 0; j < responsibilities.cols(); ++j)
    for (Eigen::Index i = 0; i < responsibilities.rows(); ++i) {
      const double w = responsibilities(i, j);
      if (w > 0.0) h[j] += w * std::log(w);  // 0 log 0 = 0
    }
  return h;
}

Eigen::VectorXd normalizedEntropy(const Eigen::MatrixXd& responsibilities) {
  Eigen::VectorXd h = Eigen::VectorXd::Zero(responsibilities.cols());
  for (Eigen::Index j = 0; j < responsibilities.cols(); ++j) {
    double mass = 0.0, wlogw = 0.0;
    for (Eigen::Index i = 0; i < responsibilities.rows(); ++i) {
      const double w = responsibilities(i, j);
      if (w > 0.0) {
        mass += w;
        wlogw += w * std::log(w);
      }
    }
    // -sum q log q with q = w / mass equals log(mass) - sum(w log w) / mass.
    if (mass > 0.0) h[j] = std::max(0.0, std::log(mass) - wlogw / mass);
  }
  return h;
}

std::string toString(CovarianceType type) {
  switch (type) {
    case CovarianceType::Full: return "full";
    case CovarianceType::Diagonal: return "diagonal";
    case CovarianceType::Tied: return "tied";
    case CovarianceType::TiedDiagonal: return "tied_diagonal";
  }
  return "unknown";
}

bool parseCovarianceType(const std::string& text, CovarianceType* type) {
  for (CovarianceType t : {CovarianceType::Full, CovarianceType::Diagonal, CovarianceType::Tied,
                           CovarianceType::TiedDiagonal})
    if (text == toString(t)) {
      *type = t;
      return true;
    }
  return false;
}

double mixtureParameterCount(int num_states, int dimension, CovarianceType type) {
  const double n = num_states, m = dimension;
  double covariance = 0.0;
  switch (type) {
    case CovarianceType::Full: covariance = n * m * (m + 1.0) / 2.0; break;
    case CovarianceType::Diagonal: covariance = n * m; break;
    case CovarianceType::Tied: covariance = m * (m + 1.0) / 2.0; break;
    case CovarianceType::TiedDiagonal: covariance = m; break;
  }
  return (n - 1.0) + n * m + covariance;
}

}  // namespace core
}  // namespace topo_em

#include "curves/fit.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <ctime>
#include <cmath>
#include <mutex>
#include <thread>

#include "base/error.h"

namespace df::curves {

// ---- Forward-mode dual numbers with N derivative slots. ----
namespace {

template <int N>
struct Dual {
  double v = 0;
  std::array<double, N> d{};
  Dual() = default;
  Dual(double x) : v(x) {}  // NOLINT: implicit from constants
};

template <int N>
inline Dual<N> operator+(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v + b.v);
  for (int i = 0; i < N; ++i) r.d[i] = a.d[i] + b.d[i];
  return r;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v - b.v);
  for (int i = 0; i < N; ++i) r.d[i] = a.d[i] - b.d[i];
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v * b.v);
  for (int i = 0; i < N; ++i) r.d[i] = a.d[i] * b.v + a.v * b.d[i];
  return r;
}
template <int N>
inline Dual<N> operator/(const Dual<N>& a, const Dual<N>& b) {
  const double inv = 1.0 / b.v;
  Dual<N> r(a.v * inv);
  for (int i = 0; i < N; ++i) r.d[i] = (a.d[i] - r.v * b.d[i]) * inv;
  return r;
}
template <int N>
inline Dual<N> operator+(const Dual<N>& a, double b) {
  Dual<N> r = a;
  r.v += b;
  return r;
}
template <int N>
inline Dual<N> operator+(double a, const Dual<N>& b) { return b + a; }
template <int N>
inline Dual<N> operator-(const Dual<N>& a, double b) { return a + (-b); }
template <int N>
inline Dual<N> operator-(double a, const Dual<N>& b) {
  Dual<N> r(a - b.v);
  for (int i = 0; i < N; ++i) r.d[i] = -b.d[i];
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& a, double b) {
  Dual<N> r(a.v * b);
  for (int i = 0; i < N; ++i) r.d[i] = a.d[i] * b;
  return r;
}
template <int N>
inline Dual<N> operator*(double a, const Dual<N>& b) { return b * a; }
template <int N>
inline Dual<N> operator/(const Dual<N>& a, double b) { return a * (1.0 / b); }
template <int N>
inline Dual<N> operator/(double a, const Dual<N>& b) { return Dual<N>(a) / b; }

// Found by piece_of (tcb.h) through argument-dependent lookup.
template <int N>
inline double value_of(const Dual<N>& x) { return x.v; }

}  // namespace

// ---- Input checks and key poses. ----

void check_fit_input(const motion::MotionClip& clip, const std::vector<double>& beats,
                     const std::string& motion_source, const std::string& beats_source) {
  clip.validate(motion_source);
  if (beats.size() < 2) {
    throw input_error(beats_source, ": needs at least 2 beats to fit curves, has ", beats.size());
  }
  for (size_t i = 0; i < beats.size(); ++i) {
    if (!std::isfinite(beats[i])) throw input_error(beats_source, ": beat ", i, " is not finite");
    if (i > 0 && !(beats[i] > beats[i - 1])) {
      throw input_error(beats_source, ": beat times are not strictly increasing at beat ", i, " (",
                        beats[i - 1], " s then ", beats[i], " s)");
    }
  }
  const double end = clip.duration_s();
  constexpr double kTol = 1e-6;
  if (beats.front() < -kTol || beats.back() > end + kTol) {
    throw input_error(beats_source, ": beats span ", beats.front(), " s to ", beats.back(),
                      " s, outside the motion's time span 0 s to ", end, " s of ", motion_source);
  }
}

namespace {

// The motion at time t: root lerp, rotations component-wise lerp of canonicalised frames.
motion::Pose sample_canonical(const motion::MotionClip& c, double time_s) {
  const double f = std::clamp(time_s * c.fps, 0.0, static_cast<double>(c.num_frames() - 1));
  const int i = std::min(static_cast<int>(std::floor(f)), c.num_frames() - 1);
  const int k = std::min(i + 1, c.num_frames() - 1);
  const double a = f - i;
  motion::Pose p;
  const auto& A = c.frames[i];
  const auto& B = c.frames[k];
  p.root_translation_m = A.root_translation_m + (B.root_translation_m - A.root_translation_m) * a;
  for (int j = 0; j < motion::kNumJoints; ++j) {
    const motion::Quat& qa = A.local_rotations[j];
    motion::Quat qb = B.local_rotations[j];
    if (motion::dot(qa, qb) < 0) qb = motion::negated(qb);
    p.local_rotations[j] = motion::normalized(motion::Quat{
        qa.x + (qb.x - qa.x) * a, qa.y + (qb.y - qa.y) * a, qa.z + (qb.z - qa.z) * a,
        qa.w + (qb.w - qa.w) * a});
  }
  return p;
}

}  // namespace

std::vector<motion::Pose> key_poses_at(const motion::MotionClip& clip,
                                       const std::vector<double>& beats) {
  motion::MotionClip c = clip;
  c.canonicalize_signs();
  std::vector<motion::Pose> keys;
  keys.reserve(beats.size());
  for (double t : beats) keys.push_back(sample_canonical(c, t));
  for (int j = 0; j < motion::kNumJoints; ++j) {
    for (size_t k = 1; k < keys.size(); ++k) {
      auto& q = keys[k].local_rotations[j];
      if (motion::dot(keys[k - 1].local_rotations[j], q) < 0) q = motion::negated(q);
    }
  }
  return keys;
}

// ---- The per-curve Levenberg-Marquardt fitter. ----
namespace {

constexpr int kSlots = 13;  // prev (alpha1, alpha2, d2), centre 7, next (alpha1, alpha2, d1)
using D13 = Dual<kSlots>;
constexpr double kRidge = 1e-9;

// theta layout per segment: 0 tension, 1 continuity, 2 bias, 3 alpha1, 4 d1, 5 alpha2, 6 d2.
enum { kT = 0, kC = 1, kB = 2, kA1 = 3, kD1 = 4, kA2 = 5, kD2 = 6 };

struct KnotMap {
  double m = 0.05;
  // u1, u2 and their derivatives wrt alpha1, alpha2.
  void eval(double a1, double a2, double* u1, double* u2, double du1[2], double du2[2]) const {
    const double e1 = std::exp(a1), e2 = std::exp(a2), s = 1.0 + e1 + e2;
    const double w0 = 1.0 / s, w1 = e1 / s, w2 = e2 / s;
    const double L = 1.0 - 3.0 * m;
    *u1 = m + L * w0;                 // ref: fit.h, softmax gaps
    *u2 = 2.0 * m + L * (w0 + w1);
    du1[0] = -L * w0 * w1;
    du1[1] = -L * w0 * w2;
    du2[0] = L * w2 * w1;
    du2[1] = -L * w2 * (1.0 - w2);
  }
  void inverse(double u1, double u2, double* a1, double* a2) const {
    const double g0 = std::max(u1 - m, 1e-6), g1 = std::max(u2 - u1 - m, 1e-6),
                 g2 = std::max(1.0 - m - u2, 1e-6);
    *a1 = std::log(g1 / g0);
    *a2 = std::log(g2 / g0);
  }
};

TcbParams params_from_theta(const double* th, const KnotMap& km) {
  TcbParams p;
  p.tension = std::tanh(th[kT]);
  p.continuity = std::tanh(th[kC]);
  p.bias = std::tanh(th[kB]);
  double du1[2], du2[2];
  km.eval(th[kA1], th[kA2], &p.u1, &p.u2, du1, du2);
  p.d1 = th[kD1];
  p.d2 = th[kD2];
  return p;
}

// The data of one curve.
struct CurveProblem {
  const std::vector<double>* tau = nullptr;  // beat times
  std::vector<double> keys;                  // key values
  std::vector<double> t, y;                  // frame times and targets in [tau0, tauN]
  std::vector<int> seg_begin;                // frames of segment k: [seg_begin[k], seg_begin[k+1])
  KnotMap km;
  bool fit_tcb = true;
  double huber = 0;  // Huber threshold (curve units); 0: plain least squares
  int num_segments() const { return static_cast<int>(keys.size()) - 1; }
};

// The loss of one residual: r^2, or Huber's (r^2 inside delta, 2 delta |r| - delta^2 outside;
// ref: Huber 1964, "Robust estimation of a location parameter"). IRLS weight: rho'(r) / 2r.
inline double loss(double r, double delta) {
  const double a = std::abs(r);
  return delta > 0 && a > delta ? delta * (2.0 * a - delta) : r * r;
}
inline double loss_weight(double r, double delta) {
  const double a = std::abs(r);
  return delta > 0 && a > delta ? delta / a : 1.0;
}

// Residuals (curve - target) of every frame, or the cost when out is null.
double cost_of(const CurveProblem& pb, const std::vector<double>& th,
               const std::vector<double>& th0, std::vector<double>* out = nullptr) {
  const int ns = pb.num_segments();
  const auto& tau = *pb.tau;
  double cost = 0;
  std::vector<TcbParams> p(ns);
  for (int k = 0; k < ns; ++k) p[k] = params_from_theta(&th[7 * k], pb.km);
  for (int k = 0; k < ns; ++k) {
    NeighbourKnotT<double> prev, next;
    if (k > 0) {
      prev.present = true;
      prev.time = tau[k - 1] + (tau[k] - tau[k - 1]) * p[k - 1].u2;
      prev.value = lerp_value(pb.keys[k - 1], pb.keys[k], p[k - 1].u2) + p[k - 1].d2;
    }
    if (k + 1 < ns) {
      next.present = true;
      next.time = tau[k + 1] + (tau[k + 2] - tau[k + 1]) * p[k + 1].u1;
      next.value = lerp_value(pb.keys[k + 1], pb.keys[k + 2], p[k + 1].u1) + p[k + 1].d1;
    }
    const SegmentKnots s =
        segment_knots(tau[k], tau[k + 1], pb.keys[k], pb.keys[k + 1], p[k], prev, next);
    for (int f = pb.seg_begin[k]; f < pb.seg_begin[k + 1]; ++f) {
      const double r = hermite_piece(s, piece_of(s, pb.t[f]), pb.t[f]) - pb.y[f];
      if (out) out->push_back(r);
      cost += loss(r, pb.huber);
    }
  }
  for (size_t i = 0; i < th.size(); ++i) {
    const double r = th[i] - th0[i];
    cost += kRidge * r * r;
  }
  return cost;
}

using Block = std::array<double, 49>;  // row-major 7 x 7

// Global parameter index of each slot for segment k (-1: none).
inline void slot_index(int k, int ns, int idx[kSlots]) {
  const int prev[3] = {kA1, kA2, kD2}, next[3] = {kA1, kA2, kD1};
  for (int i = 0; i < 3; ++i) idx[i] = k > 0 ? 7 * (k - 1) + prev[i] : -1;
  for (int i = 0; i < 7; ++i) idx[3 + i] = 7 * k + i;
  for (int i = 0; i < 3; ++i) idx[10 + i] = k + 1 < ns ? 7 * (k + 1) + next[i] : -1;
}

// Dual-number u1, u2 of a segment with alpha1, alpha2 seeded at slots sa1, sa2.
void dual_knot_times(const double* th, const KnotMap& km, int sa1, int sa2, D13* u1, D13* u2) {
  double v1, v2, du1[2], du2[2];
  km.eval(th[kA1], th[kA2], &v1, &v2, du1, du2);
  *u1 = D13(v1);
  *u2 = D13(v2);
  u1->d[sa1] = du1[0];
  u1->d[sa2] = du1[1];
  u2->d[sa1] = du2[0];
  u2->d[sa2] = du2[1];
}

// Builds J^T J (block tridiagonal: diag[k], upper[k] = block (k, k+1)) and J^T r.
void build_normal(const CurveProblem& pb, const std::vector<double>& th,
                  const std::vector<double>& th0, std::vector<Block>& diag,
                  std::vector<Block>& upper, std::vector<double>& grad) {
  const int ns = pb.num_segments();
  const auto& tau = *pb.tau;
  std::fill(diag.begin(), diag.end(), Block{});
  std::fill(upper.begin(), upper.end(), Block{});
  std::fill(grad.begin(), grad.end(), 0.0);
  for (int k = 0; k < ns; ++k) {
    const double* c = &th[7 * k];
    TcbParamsT<D13> p;
    auto tanh_dual = [&](double x, int slot) {
      const double v = std::tanh(x);
      D13 r(v);
      if (pb.fit_tcb) r.d[slot] = 1.0 - v * v;
      return r;
    };
    p.tension = tanh_dual(c[kT], 3 + kT);
    p.continuity = tanh_dual(c[kC], 3 + kC);
    p.bias = tanh_dual(c[kB], 3 + kB);
    dual_knot_times(c, pb.km, 3 + kA1, 3 + kA2, &p.u1, &p.u2);
    p.d1 = D13(c[kD1]);
    p.d1.d[3 + kD1] = 1.0;
    p.d2 = D13(c[kD2]);
    p.d2.d[3 + kD2] = 1.0;
    NeighbourKnotT<D13> prev, next;
    if (k > 0) {
      const double* q = &th[7 * (k - 1)];
      D13 u1, u2;
      dual_knot_times(q, pb.km, 0, 1, &u1, &u2);
      D13 d2(q[kD2]);
      d2.d[2] = 1.0;
      prev.present = true;
      prev.time = tau[k - 1] + (tau[k] - tau[k - 1]) * u2;
      prev.value = lerp_value(pb.keys[k - 1], pb.keys[k], u2) + d2;
    }
    if (k + 1 < ns) {
      const double* q = &th[7 * (k + 1)];
      D13 u1, u2;
      dual_knot_times(q, pb.km, 10, 11, &u1, &u2);
      D13 d1(q[kD1]);
      d1.d[12] = 1.0;
      next.present = true;
      next.time = tau[k + 1] + (tau[k + 2] - tau[k + 1]) * u1;
      next.value = lerp_value(pb.keys[k + 1], pb.keys[k + 2], u1) + d1;
    }
    const SegmentKnotsT<D13> s =
        segment_knots(tau[k], tau[k + 1], pb.keys[k], pb.keys[k + 1], p, prev, next);
    int idx[kSlots];
    slot_index(k, ns, idx);
    // Local normal matrix over the 13 slots, scattered into the blocks afterwards.
    std::array<double, kSlots * kSlots> local{};
    std::array<double, kSlots> lg{};
    // Each piece as a cubic in x = t - t_i with dual coefficients (ref: glTF 2.0 App. C Hermite
    // form expanded): c0 = x_i, c1 = m_i, c2 = (3 D / h - 2 m_i - m_{i+1}) / h,
    // c3 = (m_i + m_{i+1} - 2 D / h) / h^2, D = x_{i+1} - x_i. Then for a sample,
    // dp/dtheta = sum_k x^k dc_k/dtheta - p'(x) dt_i/dtheta.
    D13 coef[3][4];
    for (int i = 0; i < 3; ++i) {
      const D13 h = s.time[i + 1] - s.time[i];
      const D13 inv_h = 1.0 / h;
      const D13 slope = (s.value[i + 1] - s.value[i]) * inv_h;
      coef[i][0] = s.value[i];
      coef[i][1] = s.out_tan[i];
      coef[i][2] = (3.0 * slope - 2.0 * s.out_tan[i] - s.in_tan[i]) * inv_h;
      coef[i][3] = (s.out_tan[i] + s.in_tan[i] - 2.0 * slope) * inv_h * inv_h;
    }
    const double knot1 = s.time[1].v, knot2 = s.time[2].v;
    for (int f = pb.seg_begin[k]; f < pb.seg_begin[k + 1]; ++f) {
      const double tf = pb.t[f];
      const int piece = tf < knot1 ? 0 : (tf < knot2 ? 1 : 2);
      const D13* cf = coef[piece];
      const D13& ti = s.time[piece];
      const double x = tf - ti.v, x2 = x * x, x3 = x2 * x;
      const double val = cf[0].v + x * cf[1].v + x2 * cf[2].v + x3 * cf[3].v;
      const double dpdx = cf[1].v + 2.0 * x * cf[2].v + 3.0 * x2 * cf[3].v;
      const double r = val - pb.y[f];
      const double w = loss_weight(r, pb.huber);  // IRLS: J^T W J, J^T W r
      // Non-zero slots: piece 0: 0..9, piece 1: 3..9, piece 2: 3..12.
      const int lo = piece == 0 ? 0 : 3, hi = piece == 2 ? kSlots : 10;
      double g[kSlots];
      for (int a = lo; a < hi; ++a) {
        g[a] = cf[0].d[a] + x * cf[1].d[a] + x2 * cf[2].d[a] + x3 * cf[3].d[a] - dpdx * ti.d[a];
      }
      for (int a = lo; a < hi; ++a) {
        const double ga = w * g[a];
        lg[a] += ga * r;
        double* row = &local[a * kSlots];
        for (int b = a; b < hi; ++b) row[b] += ga * g[b];
      }
    }
    // Scatter: slots 0..2 -> segment k-1, 3..9 -> k, 10..12 -> k+1.
    auto block_of = [](int slot) { return slot < 3 ? -1 : (slot < 10 ? 0 : 1); };
    for (int a = 0; a < kSlots; ++a) {
      if (idx[a] < 0) continue;
      grad[idx[a]] += lg[a];
      for (int b = a; b < kSlots; ++b) {
        if (idx[b] < 0) continue;
        const double val = local[a * kSlots + b];
        if (val == 0.0) continue;
        const int ba = block_of(a), bb = block_of(b);
        const int ka = k + ba, kb = k + bb;
        const int ia = idx[a] - 7 * ka, ib = idx[b] - 7 * kb;
        if (ka == kb) {
          diag[ka][ia * 7 + ib] += val;
          if (ia != ib) diag[ka][ib * 7 + ia] += val;
        } else if (kb == ka + 1) {
          upper[ka][ia * 7 + ib] += val;
        } else {
          // Slots of k-1 and k+1 never share a row (see the piece ranges above).
        }
      }
    }
  }
  for (size_t i = 0; i < th.size(); ++i) grad[i] += kRidge * (th[i] - th0[i]);
}

// In-place Cholesky of a 7 x 7 SPD block (lower triangle, with 1 / l_jj on the diagonal);
// false when not positive definite.
bool cholesky7(Block& a) {
  for (int j = 0; j < 7; ++j) {
    double s = a[j * 7 + j];
    for (int k = 0; k < j; ++k) s -= a[j * 7 + k] * a[j * 7 + k];
    if (!(s > 0)) return false;
    const double inv_l = 1.0 / std::sqrt(s);
    a[j * 7 + j] = inv_l;  // reciprocal stored on the diagonal
    for (int i = j + 1; i < 7; ++i) {
      double t = a[i * 7 + j];
      for (int k = 0; k < j; ++k) t -= a[i * 7 + k] * a[j * 7 + k];
      a[i * 7 + j] = t * inv_l;
    }
  }
  return true;
}
// Solves L y = b (forward) and L^T x = y (backward) for a factored block.
// The factor's diagonal holds the reciprocals 1 / l_ii (set by cholesky7).
void lower_solve(const Block& l, double* b) {
  for (int i = 0; i < 7; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i * 7 + k] * b[k];
    b[i] = s * l[i * 7 + i];
  }
}
void upper_solve(const Block& l, double* b) {
  for (int i = 6; i >= 0; --i) {
    double s = b[i];
    for (int k = i + 1; k < 7; ++k) s -= l[k * 7 + i] * b[k];
    b[i] = s * l[i * 7 + i];
  }
}

// Solves the block tridiagonal SPD system (diag, upper) x = rhs by block Cholesky.
// ref: Golub & Van Loan, Matrix Computations, §4.5 (block tridiagonal LU, here symmetric).
// diag is overwritten by its factors; w is workspace (no allocation per call once sized).
bool solve_block_tridiagonal(std::vector<Block>& diag, const std::vector<Block>& upper,
                             std::vector<double>& x, std::vector<Block>& w) {
  const int n = static_cast<int>(diag.size());
  if (static_cast<int>(w.size()) < n) w.resize(n);  // w[k] = L_{k-1}^{-1} U_{k-1}, k >= 1
  for (int k = 0; k < n; ++k) {
    if (k > 0) {
      // w = L_{k-1}^{-1} U_{k-1}: solve column by column.
      Block& wk = w[k];
      for (int c = 0; c < 7; ++c) {
        double col[7];
        for (int r = 0; r < 7; ++r) col[r] = upper[k - 1][r * 7 + c];
        lower_solve(diag[k - 1], col);
        for (int r = 0; r < 7; ++r) wk[r * 7 + c] = col[r];
      }
      // S = D_k - w^T w.
      for (int i = 0; i < 7; ++i) {
        for (int j = 0; j <= i; ++j) {
          double s = 0;
          for (int r = 0; r < 7; ++r) s += wk[r * 7 + i] * wk[r * 7 + j];
          diag[k][i * 7 + j] -= s;
        }
      }
    }
    if (!cholesky7(diag[k])) return false;
    // Forward: y_k = L_k^{-1} (b_k - w_k^T y_{k-1}).
    double* b = &x[7 * k];
    if (k > 0) {
      const double* yp = &x[7 * (k - 1)];
      for (int i = 0; i < 7; ++i) {
        double s = 0;
        for (int r = 0; r < 7; ++r) s += w[k][r * 7 + i] * yp[r];
        b[i] -= s;
      }
    }
    lower_solve(diag[k], b);
  }
  for (int k = n - 1; k >= 0; --k) {
    double* b = &x[7 * k];
    if (k + 1 < n) {
      const double* xn = &x[7 * (k + 1)];
      for (int i = 0; i < 7; ++i) {
        double s = 0;
        for (int c = 0; c < 7; ++c) s += w[k + 1][i * 7 + c] * xn[c];
        b[i] -= s;
      }
    }
    upper_solve(diag[k], b);
  }
  return true;
}

struct CurveResult {
  std::vector<double> theta;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
};

CurveResult fit_one_curve(const CurveProblem& pb, std::vector<double> th, const FitOptions& opt) {
  const int ns = pb.num_segments();
  const std::vector<double> th0 = th;
  std::vector<Block> diag(ns), upper(std::max(ns - 1, 0) + 1), damped(ns);
  std::vector<double> grad(th.size()), step(th.size()), trial(th.size());
  CurveResult res;
  double cost = cost_of(pb, th, th0);
  res.initial_cost = cost;
  double lambda = 1e-3;
  bool rebuild = true;
  const bool frozen[7] = {!pb.fit_tcb, !pb.fit_tcb, !pb.fit_tcb, false, false, false, false};
  // Buffers reused across iterations (they exceed malloc's mmap threshold for long dances, so
  // allocating them per iteration cost page faults and zeroing).
  std::vector<Block> up_frozen, work;
  int it = 0;
  for (; it < opt.max_iterations; ++it) {
    if (rebuild) {
      build_normal(pb, th, th0, diag, upper, grad);
      if (!pb.fit_tcb) {
        // Frozen T, C, B: their couplings to the neighbouring segment are removed.
        up_frozen.assign(upper.begin(), upper.begin() + std::max(ns - 1, 0));
        for (auto& blk : up_frozen)
          for (int i = 0; i < 7; ++i)
            for (int j = 0; j < 7; ++j)
              if (frozen[i] || frozen[j]) blk[i * 7 + j] = 0;
      }
    }
    rebuild = false;
    // Damped system: (J^T J + rho I + lambda diag(J^T J + eps)) step = -grad.
    for (int k = 0; k < ns; ++k) {
      damped[k] = diag[k];
      for (int i = 0; i < 7; ++i) {
        double& a = damped[k][i * 7 + i];
        if (frozen[i]) {
          for (int j = 0; j < 7; ++j) damped[k][i * 7 + j] = damped[k][j * 7 + i] = 0;
          a = 1.0;
          continue;
        }
        a += kRidge + lambda * (a + 1e-12);
      }
    }
    for (size_t i = 0; i < th.size(); ++i) step[i] = frozen[i % 7] ? 0.0 : -grad[i];
    if (!solve_block_tridiagonal(damped, pb.fit_tcb ? upper : up_frozen, step, work)) {
      lambda *= 10;
      continue;
    }
    double pred = 0;  // predicted decrease: -step^T grad - 0.5 step^T JTJ step ~ via LM formula
    for (size_t i = 0; i < th.size(); ++i) {
      trial[i] = th[i] + step[i];
      pred += -step[i] * grad[i];
    }
    const double new_cost = cost_of(pb, trial, th0);
    if (new_cost < cost) {
      const double decrease = cost - new_cost;
      th.swap(trial);
      cost = new_cost;
      // Nielsen's update. ref: Madsen, Nielsen, Tingleff, "Methods for non-linear least squares
      // problems" (2004), §3.2.
      const double rho = pred > 0 ? decrease / pred : 1.0;
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * std::min(rho, 1.0) - 1.0, 3));
      rebuild = true;
      if (decrease <= opt.relative_tolerance * cost + 1e-18) {
        ++it;
        break;
      }
    } else {
      lambda *= 4.0;
      if (lambda > 1e10) {
        ++it;
        break;
      }
    }
  }
  res.theta = std::move(th);
  res.iterations = it;
  res.final_cost = cost;
  return res;
}

}  // namespace

RawCurves fit_curves(const motion::MotionClip& clip_in, const std::vector<double>& beats,
                     const FitOptions& opt, FitStats* stats) {
  const auto t_start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  check_fit_input(clip_in, beats);
  if (!(opt.knot_margin >= kKnotMargin && opt.knot_margin < 1.0 / 3.0)) {
    throw usage_error("fit: knot margin ", opt.knot_margin, " is not in [0.01, 1/3)");
  }
  if (opt.max_iterations < 0) throw usage_error("fit: max_iterations < 0");
  motion::MotionClip clip = clip_in;
  clip.canonicalize_signs();

  RawCurves raw;
  raw.beat_times_s = beats;
  raw.key_poses = key_poses_at(clip, beats);
  const int n = raw.num_keys(), ns = n - 1;
  raw.segments.assign(ns, {});
  const std::vector<double> key_values = canonical_key_values(raw.key_poses);

  // Frames inside [first beat, last beat] and their segments.
  std::vector<double> times;
  std::vector<int> frame_index;
  for (int f = 0; f < clip.num_frames(); ++f) {
    const double t = f / clip.fps;
    if (t < beats.front() || t > beats.back()) continue;
    times.push_back(t);
    frame_index.push_back(f);
  }
  std::vector<int> seg_begin(ns + 1, 0);
  for (int k = 1; k < ns; ++k) {
    seg_begin[k] = static_cast<int>(std::lower_bound(times.begin(), times.end(), beats[k]) -
                                    times.begin());
  }
  seg_begin[ns] = static_cast<int>(times.size());
  const int nf = static_cast<int>(times.size());
  // Targets: per joint, frames sign-aligned with the line between their segment's keys.
  std::vector<std::array<double, kNumCurves>> targets(nf);
  for (int i = 0; i < nf; ++i) {
    const motion::Pose& p = clip.frames[frame_index[i]];
    targets[i] = pose_to_values(p);
  }
  for (int k = 0; k < ns; ++k) {
    for (int i = seg_begin[k]; i < seg_begin[k + 1]; ++i) {
      const double s = (times[i] - beats[k]) / (beats[k + 1] - beats[k]);
      for (int j = 0; j < motion::kNumJoints; ++j) {
        double dot = 0;
        for (int c = 0; c < 4; ++c) {
          const int cv = rotation_curve(j, c);
          const double line = key_values[static_cast<size_t>(cv) * n + k] * (1 - s) +
                              key_values[static_cast<size_t>(cv) * n + k + 1] * s;
          dot += line * targets[i][cv];
        }
        if (dot < 0) {
          for (int c = 0; c < 4; ++c) targets[i][rotation_curve(j, c)] *= -1;
        }
      }
    }
  }

  KnotMap km;
  km.m = opt.knot_margin;
  std::vector<CurveResult> results(kNumCurves);
  std::atomic<int> next{0};
  auto worker = [&]() {
    for (int c = next++; c < kNumCurves; c = next++) {
      CurveProblem pb;
      pb.tau = &raw.beat_times_s;
      pb.keys.assign(key_values.begin() + static_cast<size_t>(c) * n,
                     key_values.begin() + static_cast<size_t>(c + 1) * n);
      pb.t = times;
      pb.y.resize(nf);
      for (int i = 0; i < nf; ++i) pb.y[i] = targets[i][c];
      pb.seg_begin = seg_begin;
      pb.km = km;
      pb.fit_tcb = opt.fit_tcb;
      // Start point: t = c = b = 0, u at thirds, d from the motion at the knot times.
      std::vector<double> th(static_cast<size_t>(7) * ns, 0.0);
      for (int k = 0; k < ns; ++k) {
        const double u1 = 1.0 / 3.0, u2 = 2.0 / 3.0, dur = beats[k + 1] - beats[k];
        km.inverse(u1, u2, &th[7 * k + kA1], &th[7 * k + kA2]);
        const auto at = [&](double u) {
          // The dense target at tau_k + u D: linear between frames, sign-aligned like targets.
          const double t = beats[k] + u * dur;
          const double line = pb.keys[k] + (pb.keys[k + 1] - pb.keys[k]) * u;
          double v;
          if (c < 3) {
            v = pose_to_values(sample_canonical(clip, t))[c];
          } else {
            const int j = (c - 3) / 4;
            motion::Pose p = sample_canonical(clip, t);
            auto vals = pose_to_values(p);
            double dot = 0;
            for (int cc = 0; cc < 4; ++cc) {
              const int cv = rotation_curve(j, cc);
              dot += vals[cv] * (key_values[static_cast<size_t>(cv) * n + k] * (1 - u) +
                                 key_values[static_cast<size_t>(cv) * n + k + 1] * u);
            }
            v = dot < 0 ? -vals[c] : vals[c];
          }
          return v - line;
        };
        th[7 * k + kD1] = at(u1);
        th[7 * k + kD2] = at(u2);
      }
      if (opt.huber_k > 0) {
        // Huber threshold: huber_k robust standard deviations (1.4826 MAD) of the residuals at
        // the start point, at least huber_floor.
        std::vector<double> r;
        cost_of(pb, th, th, &r);
        for (double& x : r) x = std::abs(x);
        double mad = 0;
        if (!r.empty()) {
          std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
          mad = r[r.size() / 2];
        }
        pb.huber = std::max(opt.huber_k * 1.4826 * mad, opt.huber_floor);
      }
      if (!opt.fit_tcb) {
        results[c] = fit_one_curve(pb, std::move(th), opt);
      } else {
        // Two starts, the better kept (the problem is not convex): the default start point, and
        // the Catmull-Rom optimum (15 iterations with t = c = b = 0) as a continuation.
        CurveResult direct = fit_one_curve(pb, th, opt);
        CurveResult best = direct;
        if (opt.two_starts) {
          CurveProblem cr = pb;
          cr.fit_tcb = false;
          FitOptions cr_opt = opt;
          cr_opt.max_iterations = std::min(opt.max_iterations, 15);
          const CurveResult first = fit_one_curve(cr, th, cr_opt);
          CurveResult second = fit_one_curve(pb, first.theta, opt);
          if (second.final_cost < direct.final_cost) best = second;
          best.iterations = direct.iterations + first.iterations + second.iterations;
          best.initial_cost = direct.initial_cost;
        }
        results[c] = std::move(best);
      }

    }
  };
  int threads = opt.num_threads > 0 ? opt.num_threads
                                    : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, kNumCurves);
  if (threads == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }

  double mean_it = 0, c0 = 0, c1 = 0;
  int max_it = 0;
  for (int c = 0; c < kNumCurves; ++c) {
    const CurveResult& r = results[c];
    for (int k = 0; k < ns; ++k) raw.segments[k][c] = params_from_theta(&r.theta[7 * k], km);
    mean_it += r.iterations;
    max_it = std::max(max_it, r.iterations);
    c0 += r.initial_cost;
    c1 += r.final_cost;
  }
  if (!opt.fit_tcb) {
    for (auto& seg : raw.segments)
      for (auto& p : seg) p.tension = p.continuity = p.bias = 0;
  }
  raw.validate("fit");
  if (stats) {
    stats->num_frames = nf;
    stats->max_iterations = max_it;
    stats->mean_iterations = mean_it / kNumCurves;
    stats->initial_cost = c0;
    stats->final_cost = c1;
    stats->cpu_s = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    stats->time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  }
  return raw;
}

// ---- Reconstruction errors. ----

ReconstructionError reconstruction_error(const motion::MotionClip& ref,
                                         const std::function<motion::Pose(double)>& model,
                                         double start_s, double end_s) {
  ReconstructionError e;
  const auto& sk = motion::smpl_skeleton();
  double root_sum = 0, rot_sum = 0, fk_sum = 0;
  std::vector<double> fk_all, rot_all;
  for (int f = 0; f < ref.num_frames(); ++f) {
    const double t = f / ref.fps;
    if (t < start_s - 1e-9 || t > end_s + 1e-9) continue;
    const motion::Pose& a = ref.frames[f];
    const motion::Pose b = model(t);
    const double root_mm = 1000.0 * motion::norm(a.root_translation_m - b.root_translation_m);
    root_sum += root_mm;
    e.root_max_mm = std::max(e.root_max_mm, root_mm);
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const double deg =
          motion::angle_between(a.local_rotations[j], b.local_rotations[j]) * 180.0 / M_PI;
      rot_sum += deg;
      rot_all.push_back(deg);
      if (deg > e.rotation_max_deg) {
        e.rotation_max_deg = deg;
        e.rotation_max_joint = j;
        e.rotation_max_time_s = t;
      }
    }
    const auto wa = motion::forward_kinematics(sk, a), wb = motion::forward_kinematics(sk, b);
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const double mm = 1000.0 * motion::norm(wa.positions_m[j] - wb.positions_m[j]);
      fk_sum += mm;
      fk_all.push_back(mm);
      if (mm > e.fk_max_mm) {
        e.fk_max_mm = mm;
        e.fk_max_joint = j;
        e.fk_max_time_s = t;
      }
    }
    ++e.num_frames;
  }
  if (e.num_frames > 0) {
    e.root_mean_mm = root_sum / e.num_frames;
    e.rotation_mean_deg = rot_sum / (e.num_frames * motion::kNumJoints);
    e.fk_mean_mm = fk_sum / (e.num_frames * motion::kNumJoints);
    // Nearest-rank percentiles.
    auto pct = [](std::vector<double>& v, double q) {
      const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::ceil(q * v.size())) - 1);
      std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
      return v[k];
    };
    e.fk_p95_mm = pct(fk_all, 0.95);
    e.fk_p99_mm = pct(fk_all, 0.99);
    e.rotation_p99_deg = pct(rot_all, 0.99);
  }
  return e;
}

ReconstructionError curves_error(const motion::MotionClip& reference, const Curves& curves) {
  return reconstruction_error(
      reference, [&](double t) { return curves.pose_at(t); }, curves.start_s(), curves.end_s());
}

ReconstructionError linear_error(const motion::MotionClip& reference,
                                 const std::vector<double>& beats) {
  check_fit_input(reference, beats);
  const std::vector<motion::Pose> keys = key_poses_at(reference, beats);
  auto model = [&](double t) {
    auto it = std::upper_bound(beats.begin(), beats.end(), t);
    int k = std::clamp(static_cast<int>(it - beats.begin()) - 1, 0,
                       static_cast<int>(beats.size()) - 2);
    const double s = std::clamp((t - beats[k]) / (beats[k + 1] - beats[k]), 0.0, 1.0);
    motion::Pose p;
    p.root_translation_m = keys[k].root_translation_m +
                           (keys[k + 1].root_translation_m - keys[k].root_translation_m) * s;
    for (int j = 0; j < motion::kNumJoints; ++j) {
      p.local_rotations[j] =
          motion::slerp(keys[k].local_rotations[j], keys[k + 1].local_rotations[j], s);
    }
    return p;
  };
  return reconstruction_error(reference, model, beats.front(), beats.back());
}

}  // namespace df::curves

#include "curves/curve_lm.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "curves/block_tridiagonal.h"
#include "curves/dual.h"

namespace df::curves::detail {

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

namespace {

constexpr int kSlots = 13;  // prev (alpha1, alpha2, d2), centre 7, next (alpha1, alpha2, d1)
using D13 = Dual<kSlots>;
constexpr double kRidge = 1e-9;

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

}  // namespace

// Residuals (curve - target) of every frame, or the cost when out is null.
double cost_of(const CurveProblem& pb, const std::vector<double>& th,
               const std::vector<double>& th0, std::vector<double>* out) {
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

namespace {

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

// Segment k's knots as dual numbers over its 13 slots (see slot_index): its own 7 parameters and
// the neighbouring knots' (alpha1, alpha2, d) of segments k-1 and k+1.
SegmentKnotsT<D13> dual_segment_knots(const CurveProblem& pb, const std::vector<double>& th, int k) {
  const int ns = pb.num_segments();
  const auto& tau = *pb.tau;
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
  return segment_knots(tau[k], tau[k + 1], pb.keys[k], pb.keys[k + 1], p, prev, next);
}

// Adds segment k's local normal matrix (upper triangle over its 13 slots) and gradient into the
// blocks: slots 0..2 -> segment k-1, 3..9 -> k, 10..12 -> k+1.
void scatter_local(int k, const int idx[kSlots], const std::array<double, kSlots * kSlots>& local,
                   const std::array<double, kSlots>& lg, std::vector<Block>& diag, std::vector<Block>& upper,
                   std::vector<double>& grad) {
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
        // Slots of k-1 and k+1 never share a row (see the piece ranges in build_normal).
      }
    }
  }
}

// Builds J^T J (block tridiagonal: diag[k], upper[k] = block (k, k+1)) and J^T r.
void build_normal(const CurveProblem& pb, const std::vector<double>& th,
                  const std::vector<double>& th0, std::vector<Block>& diag,
                  std::vector<Block>& upper, std::vector<double>& grad) {
  const int ns = pb.num_segments();
  std::fill(diag.begin(), diag.end(), Block{});
  std::fill(upper.begin(), upper.end(), Block{});
  std::fill(grad.begin(), grad.end(), 0.0);
  for (int k = 0; k < ns; ++k) {
    const SegmentKnotsT<D13> s = dual_segment_knots(pb, th, k);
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
    scatter_local(k, idx, local, lg, diag, upper, grad);
  }
  for (size_t i = 0; i < th.size(); ++i) grad[i] += kRidge * (th[i] - th0[i]);
}

}  // namespace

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

}  // namespace df::curves::detail

// The per-curve Levenberg-Marquardt fitter behind fit_curves (fit.h): one curve's problem (its
// keys, frame targets and segments), the parameters theta of its segments, the cost and the
// iterations (Marquardt's diagonal scaling, Nielsen-style damping updates, exact Jacobian from
// dual numbers, block tridiagonal normal equations).
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "curves/fit.h"
#include "curves/tcb.h"

namespace df::curves::detail {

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

// The segment's parameters from its 7 thetas (bounded by tanh and the knot softmax, fit.h).
TcbParams params_from_theta(const double* th, const KnotMap& km);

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

// Residuals (curve - target) of every frame appended to out, or only the cost when out is null;
// the cost includes the ridge towards th0.
double cost_of(const CurveProblem& pb, const std::vector<double>& th,
               const std::vector<double>& th0, std::vector<double>* out = nullptr);

struct CurveResult {
  std::vector<double> theta;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
};

// Levenberg-Marquardt from the start point th (also the ridge's centre), at most
// opt.max_iterations iterations; opt.relative_tolerance stops it.
CurveResult fit_one_curve(const CurveProblem& pb, std::vector<double> th, const FitOptions& opt);

}  // namespace df::curves::detail

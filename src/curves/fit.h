// Curve fitting: the training labels of stage 2 (docs/DESIGN.md §4, "Curve fitting").
//
//   df::curves::FitStats stats;
//   df::curves::RawCurves raw = df::curves::fit_curves(clip, beat_times_s, {}, &stats);
//   df::curves::ReconstructionError e = df::curves::curves_error(clip, df::curves::Curves(raw));
//
// Key poses are the dense motion at the beat times (root: linear interpolation between frames;
// rotations: component-wise interpolation of the sign-canonicalised frames, normalised). Then, per
// curve, the 7 parameters of every segment jointly minimise
//   sum over frames f in [first beat, last beat] of L(curve(t_f) - y_f)  +  rho |theta - theta0|^2
// with L Huber's loss (r^2 inside a threshold delta, 2 delta |r| - delta^2 outside; delta from
// each curve's start residuals, FitOptions::huber_k; huber_k = 0: L(r) = r^2)
// where y_f is the frame's value (quaternions sign-aligned with the keys of their segment) and
// rho = 1e-9 a tiny ridge towards the start point that keeps unobserved parameters (segments
// shorter than a frame) defined. Bounds hold by construction (reparametrisation):
//   tension, continuity, bias = tanh(theta);
//   (u1 - m, u2 - u1 - m, 1 - m - u2) = (1 - 3m) softmax(0, alpha1, alpha2), m = knot_margin.
// The optimiser is Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen-style damping
// updates) with the exact Jacobian from forward-mode dual numbers. Segment k's parameters only
// affect frames of segments k-1..k+1, so the normal equations are block tridiagonal (7 x 7
// blocks) and are solved exactly by block Cholesky: the cost per iteration is linear in the
// number of segments. Curves are independent and fitted in parallel threads.
// Start point: t = c = b = 0, u = 1/3, 2/3, d = the dense motion at those times minus the line;
// with two_starts (default) also the Catmull-Rom optimum, the lower final cost kept per curve.
// mean_iterations / max_iterations in FitStats count all the runs of a curve.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "curves/reconstruction_error.h"
#include "curves/tcb.h"
#include "motion/clip.h"

namespace df::curves {

struct FitOptions {
  bool fit_tcb = true;        // false: tension = continuity = bias = 0 (Catmull-Rom knots)
  int max_iterations = 40;    // Levenberg-Marquardt iterations per curve (accepted or not)
  int num_threads = 0;        // 0: std::thread::hardware_concurrency()
  double knot_margin = 0.05;  // minimum knot gap as a fraction of the segment, >= kKnotMargin
  double relative_tolerance = 1e-6;  // stop when an accepted step lowers the cost less than this
  // Fit each curve from two start points and keep the better: the default one, and the
  // Catmull-Rom optimum (15 iterations with t = c = b = 0 first). About 2.4x the time.
  bool two_starts = true;
  // Robust loss: Huber with threshold huber_k x 1.4826 x the median absolute residual of each
  // curve at its start point (at least huber_floor, curve units), by iteratively reweighted
  // Gauss-Newton (default 2); 0: plain least squares. Keeps single-frame glitches of the data (e.g.
  // retargeting twist flips) from pulling the curves (docs/CURVES.md).
  double huber_k = 2;
  double huber_floor = 1e-4;

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

struct FitStats {
  double time_s = 0;          // wall-clock time of fit_curves
  double cpu_s = 0;           // CPU time of the process during fit_curves (all threads)
  int num_frames = 0;         // frames inside [first beat, last beat]
  int max_iterations = 0;     // the most iterations any curve took
  double mean_iterations = 0; // over the 99 curves
  double initial_cost = 0;    // sum over curves of the squared error at the start point
  double final_cost = 0;      // ... at the end
};

// Throws df::input_error naming the source (motion_source or beats_source) when: the clip is
// invalid (no frames, bad fps, NaN / infinite values, non-unit rotations), there are fewer than
// two beats, a beat time is not finite or the times are not strictly increasing, or a beat lies
// outside the motion's time span [0, (frames - 1) / fps] (1e-6 s tolerance).
void check_fit_input(const motion::MotionClip& clip, const std::vector<double>& beat_times_s,
                     const std::string& motion_source = "motion",
                     const std::string& beats_source = "beats");

// The key poses: the motion at the beat times, rotations sign-canonicalised along the keys.
std::vector<motion::Pose> key_poses_at(const motion::MotionClip& clip,
                                       const std::vector<double>& beat_times_s);

// Fits the curves (see above). Calls check_fit_input first; throws usage_error for bad options.
// The result is valid (RawCurves::validate passes).
RawCurves fit_curves(const motion::MotionClip& clip, const std::vector<double>& beat_times_s,
                     const FitOptions& options = {}, FitStats* stats = nullptr);

}  // namespace df::curves

#include "curves/fit.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <ctime>
#include <functional>
#include <thread>

#include "base/error.h"
#include "curves/curve_lm.h"

namespace df::curves {

using detail::CurveProblem;
using detail::CurveResult;
using detail::KnotMap;

void FitOptions::validate() const {
  if (!(knot_margin >= kKnotMargin && knot_margin < 1.0 / 3.0)) {
    throw usage_error("fit options: knot_margin ", knot_margin, " is not in [", kKnotMargin, ", 1/3)");
  }
  if (max_iterations < 0) throw usage_error("fit options: max_iterations ", max_iterations, " must be >= 0");
  if (num_threads < 0) throw usage_error("fit options: num_threads ", num_threads, " must be >= 0 (0: all cores)");
  if (!(relative_tolerance >= 0 && relative_tolerance < 1)) {
    throw usage_error("fit options: relative_tolerance ", relative_tolerance, " is not in [0, 1)");
  }
  if (!(huber_k >= 0 && huber_k <= 1e6)) throw usage_error("fit options: huber_k ", huber_k, " is not in [0, 1e6]");
  if (!(huber_floor > 0 && std::isfinite(huber_floor))) {
    throw usage_error("fit options: huber_floor ", huber_floor, " must be finite and > 0");
  }
}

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

namespace {

// The frames inside [first beat, last beat] and the beat segment each falls in.
struct FrameWindow {
  std::vector<double> times;     // frame times (s)
  std::vector<int> frame_index;  // the clip's frame of each time
  std::vector<int> seg_begin;    // frames of segment k: [seg_begin[k], seg_begin[k+1])
  int num_frames() const { return static_cast<int>(times.size()); }
};

FrameWindow frame_window(const motion::MotionClip& clip, const std::vector<double>& beats) {
  const int ns = static_cast<int>(beats.size()) - 1;
  FrameWindow w;
  for (int f = 0; f < clip.num_frames(); ++f) {
    const double t = f / clip.fps;
    if (t < beats.front() || t > beats.back()) continue;
    w.times.push_back(t);
    w.frame_index.push_back(f);
  }
  w.seg_begin.assign(ns + 1, 0);
  for (int k = 1; k < ns; ++k) {
    w.seg_begin[k] = static_cast<int>(std::lower_bound(w.times.begin(), w.times.end(), beats[k]) -
                                      w.times.begin());
  }
  w.seg_begin[ns] = w.num_frames();
  return w;
}

// Per frame of the window, the curve values of its pose, each joint's quaternion sign-aligned
// with the line between its segment's keys. key_values: curve-major, n keys per curve.
std::vector<std::array<double, kNumCurves>> aligned_targets(const motion::MotionClip& clip,
                                                            const std::vector<double>& beats,
                                                            const FrameWindow& w,
                                                            const std::vector<double>& key_values) {
  const int n = static_cast<int>(beats.size()), ns = n - 1, nf = w.num_frames();
  std::vector<std::array<double, kNumCurves>> targets(nf);
  for (int i = 0; i < nf; ++i) {
    const motion::Pose& p = clip.frames[w.frame_index[i]];
    targets[i] = pose_to_values(p);
  }
  for (int k = 0; k < ns; ++k) {
    for (int i = w.seg_begin[k]; i < w.seg_begin[k + 1]; ++i) {
      const double s = (w.times[i] - beats[k]) / (beats[k + 1] - beats[k]);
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
  return targets;
}

// Start point of curve c: t = c = b = 0, u at thirds, d from the motion at the knot times.
std::vector<double> start_theta(const motion::MotionClip& clip, const std::vector<double>& beats,
                                const std::vector<double>& key_values, const CurveProblem& pb,
                                int c) {
  using namespace detail;
  const int n = static_cast<int>(beats.size()), ns = n - 1;
  const KnotMap& km = pb.km;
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
  return th;
}

// Huber threshold: huber_k robust standard deviations (1.4826 MAD) of the residuals at the start
// point th, at least huber_floor. ref: Huber 1964; Rousseeuw & Croux 1993 (MAD consistency 1.4826).
double huber_threshold(const CurveProblem& pb, const std::vector<double>& th, const FitOptions& opt) {
  std::vector<double> r;
  detail::cost_of(pb, th, th, &r);
  for (double& x : r) x = std::abs(x);
  double mad = 0;
  if (!r.empty()) {
    std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
    mad = r[r.size() / 2];
  }
  return std::max(opt.huber_k * 1.4826 * mad, opt.huber_floor);
}

// One curve from its start point th. With T, C, B fitted: two starts, the better kept (the problem
// is not convex): th itself, and the Catmull-Rom optimum (15 iterations with t = c = b = 0) as a
// continuation.
CurveResult fit_from_starts(const CurveProblem& pb, std::vector<double> th, const FitOptions& opt) {
  if (!opt.fit_tcb) return detail::fit_one_curve(pb, std::move(th), opt);
  CurveResult direct = detail::fit_one_curve(pb, th, opt);
  CurveResult best = direct;
  if (opt.two_starts) {
    CurveProblem cr = pb;
    cr.fit_tcb = false;
    FitOptions cr_opt = opt;
    cr_opt.max_iterations = std::min(opt.max_iterations, 15);
    const CurveResult first = detail::fit_one_curve(cr, th, cr_opt);
    CurveResult second = detail::fit_one_curve(pb, first.theta, opt);
    if (second.final_cost < direct.final_cost) best = second;
    best.iterations = direct.iterations + first.iterations + second.iterations;
    best.initial_cost = direct.initial_cost;
  }
  return best;
}

// Runs work on `threads` threads (1: on the caller's).
void run_on_threads(int threads, const std::function<void()>& work) {
  if (threads == 1) {
    work();
    return;
  }
  std::vector<std::thread> pool;
  for (int i = 0; i < threads; ++i) pool.emplace_back(work);
  for (auto& th : pool) th.join();
}

}  // namespace

RawCurves fit_curves(const motion::MotionClip& clip_in, const std::vector<double>& beats,
                     const FitOptions& opt, FitStats* stats) {
  const auto t_start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  check_fit_input(clip_in, beats);
  opt.validate();
  motion::MotionClip clip = clip_in;
  clip.canonicalize_signs();

  RawCurves raw;
  raw.beat_times_s = beats;
  raw.key_poses = key_poses_at(clip, beats);
  const int n = raw.num_keys(), ns = n - 1;
  raw.segments.assign(ns, {});
  const std::vector<double> key_values = canonical_key_values(raw.key_poses);
  const FrameWindow window = frame_window(clip, beats);
  const int nf = window.num_frames();
  const std::vector<std::array<double, kNumCurves>> targets =
      aligned_targets(clip, beats, window, key_values);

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
      pb.t = window.times;
      pb.y.resize(nf);
      for (int i = 0; i < nf; ++i) pb.y[i] = targets[i][c];
      pb.seg_begin = window.seg_begin;
      pb.km = km;
      pb.fit_tcb = opt.fit_tcb;
      std::vector<double> th = start_theta(clip, beats, key_values, pb, c);
      if (opt.huber_k > 0) pb.huber = huber_threshold(pb, th, opt);
      results[c] = fit_from_starts(pb, std::move(th), opt);
    }
  };
  const int threads = opt.num_threads > 0 ? opt.num_threads
                                          : static_cast<int>(std::thread::hardware_concurrency());
  run_on_threads(std::clamp(threads, 1, kNumCurves), worker);

  double mean_it = 0, c0 = 0, c1 = 0;
  int max_it = 0;
  for (int c = 0; c < kNumCurves; ++c) {
    const CurveResult& r = results[c];
    for (int k = 0; k < ns; ++k) raw.segments[k][c] = detail::params_from_theta(&r.theta[7 * k], km);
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

}  // namespace df::curves

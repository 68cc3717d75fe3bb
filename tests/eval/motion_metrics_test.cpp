// The motion metrics on small cases whose values are worked out by hand.
#include "eval/motion_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

#include "base/error.h"
#include "test_util.h"

namespace df::eval {
namespace {

using motion::MotionClip;
using motion::Pose;
using motion::Quat;
using motion::Vec3;
constexpr double kPi = std::numbers::pi;

// A clip whose root follows root(t) (metres) and whose joints keep fixed rotations, so every
// joint translates with the root.
MotionClip translating_clip(double fps, int frames, const std::function<Vec3(double)>& root) {
  MotionClip c;
  c.fps = fps;
  for (int k = 0; k < frames; ++k) {
    Pose p;
    p.root_translation_m = root(k / fps);
    c.frames.push_back(p);
  }
  return c;
}

// A dancing-ish clip: the root sways and every joint oscillates about its own axis.
MotionClip dancing_clip(double fps, int frames, double phase, double amp = 0.5) {
  MotionClip c;
  c.fps = fps;
  for (int k = 0; k < frames; ++k) {
    const double t = k / fps;
    Pose p;
    p.root_translation_m = {0.2 * std::sin(2 * kPi * 0.5 * t + phase), 0.9,
                            0.1 * std::cos(2 * kPi * 0.25 * t)};
    for (int j = 1; j < motion::kNumJoints; ++j) {
      const double a = amp * std::sin(2 * kPi * (0.5 + 0.1 * j) * t + phase + j);
      const Vec3 axis = motion::normalized(Vec3{std::sin(j * 1.0), std::cos(j * 2.0), 0.5});
      p.local_rotations[j] = motion::from_axis_angle(axis, a);
    }
    c.frames.push_back(p);
  }
  return c;
}

EvalClip eval_clip(std::string name, MotionClip m, std::vector<double> beats = {}) {
  return {std::move(name), std::move(m), std::move(beats)};
}

// ---- NPSS ----

FeatureSequence one_dim(const std::function<double(int)>& f, int n) {
  FeatureSequence s(n);
  for (int t = 0; t < n; ++t) s[t] = {f(t)};
  return s;
}

TEST(motion_metrics_test, npss_of_identical_sequences_is_zero) {
  auto x = one_dim([](int t) { return std::sin(0.3 * t) + 0.1 * t; }, 50);
  EXPECT_NEAR(npss({x}, {x}, false), 0.0, 1e-12);
  EXPECT_NEAR(npss({x}, {x}, true), 0.0, 1e-12);
}

TEST(motion_metrics_test, npss_of_two_frequencies_by_hand) {
  // T = 8: cos at bin 1 puts half its power in bins 1 and 7, cos at bin 2 in bins 2 and 6.
  // CDFs [0 .5 .5 .5 .5 .5 .5 1] vs [0 0 .5 .5 .5 .5 1 1]: EMD = 0.5 + 0.5 = 1.
  auto gt = one_dim([](int t) { return std::cos(2 * kPi * t / 8); }, 8);
  auto pred = one_dim([](int t) { return std::cos(2 * kPi * 2 * t / 8); }, 8);
  EXPECT_NEAR(npss({gt}, {pred}, true), 1.0, 1e-12);
  EXPECT_NEAR(npss({gt}, {pred}, false), 1.0, 1e-12);  // real spectra: the quirk changes nothing
}

TEST(motion_metrics_test, npss_weights_by_ground_truth_power) {
  // dim 0: EMD 1 with GT power 32 (|X_1|^2 = |X_7|^2 = 16); dim 1: EMD 0 with power 128.
  FeatureSequence gt(8), pred(8);
  for (int t = 0; t < 8; ++t) {
    gt[t] = {std::cos(2 * kPi * t / 8), 2 * std::cos(2 * kPi * t / 8)};
    pred[t] = {std::cos(2 * kPi * 2 * t / 8), 2 * std::cos(2 * kPi * t / 8)};
  }
  EXPECT_NEAR(npss({gt}, {pred}, true), 32.0 / 160.0, 1e-12);
}

TEST(motion_metrics_test, npss_real_part_quirk_breaks_shift_invariance) {
  // x = cos(bin 1) + cos(bin 2), T = 8, shifted by one frame: |X|^2 is unchanged (NPSS 0), but
  // Re(X')^2 = 8 at bins 1, 7 and 0 at bins 2, 6: CDF [0 .5 .5 .5 .5 .5 .5 1] against the GT's
  // [0 .25 .5 .5 .5 .5 .75 1]: EMD 0.5.
  auto x = [](int t) { return std::cos(2 * kPi * t / 8) + std::cos(2 * kPi * 2 * t / 8); };
  auto gt = one_dim(x, 8);
  auto pred = one_dim([&](int t) { return x((t + 7) % 8); }, 8);
  EXPECT_NEAR(npss({gt}, {pred}, true), 0.0, 1e-12);
  EXPECT_NEAR(npss({gt}, {pred}, false), 0.5, 1e-12);
}

TEST(motion_metrics_test, npss_fft_handles_any_length) {
  // 1-d, T = 7 (Bluestein path): a pure cosine at bin 1 against one at bin 3. Power halves at
  // bins 1, 6 vs 3, 4: CDFs [0 .5 .5 .5 .5 .5 1] vs [0 0 0 .5 1 1 1]: EMD .5+.5+0+.5+.5 = 2.
  auto gt = one_dim([](int t) { return std::cos(2 * kPi * t / 7); }, 7);
  auto pred = one_dim([](int t) { return std::cos(2 * kPi * 3 * t / 7); }, 7);
  EXPECT_NEAR(npss({gt}, {pred}, true), 2.0, 1e-12);
  EXPECT_THROW(npss({gt}, {one_dim([](int) { return 0.0; }, 6)}, true), df::Error);
}

TEST(motion_metrics_test, npss_features_are_quaternion_plus_position_per_joint) {
  ClipJoints j = clip_joints(dancing_clip(30, 10, 0.0), 30, "clip");
  FeatureSequence f = npss_features(j);
  ASSERT_EQ(f.size(), 10u);
  ASSERT_EQ(f[0].size(), 24u * 7u);
  // Joint 5 at frame 3: its rotation then its zero-start position.
  EXPECT_DOUBLE_EQ(f[3][5 * 7 + 3], j.rotations[3][5].w);
  EXPECT_NEAR(f[3][5 * 7 + 4], j.positions_m[3][5].x - j.positions_m[0][0].x, 1e-15);
  // Frame 0's root position is the origin.
  EXPECT_EQ(f[0][4], 0.0);
}

// ---- PFD, VFD, PVar ----

TEST(motion_metrics_test, position_and_velocity_features_by_hand) {
  // Root moving at (1, 0, 0) m/s: root-relative positions are the rest pose; velocities (1,0,0).
  ClipJoints j = clip_joints(translating_clip(10, 5, [](double t) { return Vec3{t, 1, 0}; }), 10,
                             "clip");
  const auto rest = motion::smpl_skeleton().rest_positions_m();
  FeatureSequence p = position_features(j), v = velocity_features(j);
  ASSERT_EQ(p.size(), 5u);
  ASSERT_EQ(v.size(), 4u);
  for (int k = 0; k < 24; ++k) {
    EXPECT_NEAR(p[2][3 * k + 1], rest[k].y - rest[0].y, 1e-12);
    EXPECT_NEAR(v[1][3 * k + 0], 1.0, 1e-12);
    EXPECT_NEAR(v[1][3 * k + 2], 0.0, 1e-12);
  }
}

TEST(motion_metrics_test, vfd_of_a_known_velocity_shift) {
  // Generated: the rest pose moving at 1 m/s along x; reference: the same, standing still.
  // Both velocity sets are constant (zero covariance): VFD = 24 joints * (1 m/s)^2 = 24.
  // Root-relative positions are identical: PFD = 0.
  std::vector<EvalClip> gen, ref;
  for (int i = 0; i < 2; ++i) {
    gen.push_back(eval_clip("g", translating_clip(30, 31, [](double t) { return Vec3{t, 1, 0}; })));
    ref.push_back(eval_clip("r", translating_clip(30, 31, [](double) { return Vec3{0, 1, 0}; })));
  }
  MetricsOptions o;
  o.fps = 30;
  MetricsRow row = compute_metrics_row("moving", gen, ref, o);
  EXPECT_NEAR(row.vfd, 24.0, 1e-9);
  EXPECT_NEAR(row.pfd, 0.0, 1e-9);
}

TEST(motion_metrics_test, position_variance_by_hand) {
  // Clip A stands still; clip B's root moves at 1 m/s along x (10 fps, 5 frames). At time t the
  // two differ by t in x for every joint: variance (ddof 0) t^2 / 4. Mean over t = 0 .. 0.4 s:
  // (0 + .01 + .04 + .09 + .16) / 5 / 4 = 0.015 m^2.
  ClipJoints a = clip_joints(translating_clip(10, 5, [](double) { return Vec3{0, 1, 0}; }), 10, "a");
  ClipJoints b = clip_joints(translating_clip(10, 5, [](double t) { return Vec3{t, 1, 0}; }), 10, "b");
  EXPECT_NEAR(position_variance({a, b}), 0.015, 1e-12);
  EXPECT_NEAR(position_variance({a, a}), 0.0, 1e-15);
  EXPECT_TRUE(std::isnan(position_variance({a})));
}

// ---- BC ----

// Root x(t) with speed 1 - cos(2 pi t / P) m/s: it stops at every multiple of P seconds.
MotionClip stopping_clip(double fps, double duration_s, double period_s, double phase_s = 0) {
  const int frames = static_cast<int>(std::lround(duration_s * fps)) + 1;
  return translating_clip(fps, frames, [=](double t) {
    const double u = t - phase_s;
    return Vec3{u - std::sin(2 * kPi * u / period_s) * period_s / (2 * kPi), 1, 0};
  });
}

TEST(motion_metrics_test, kinematic_beats_are_the_speed_minima) {
  ClipJoints j = clip_joints(stopping_clip(60, 2.0, 0.5), 60, "clip");
  std::vector<double> kb = kinematic_beats_s(j);
  ASSERT_EQ(kb.size(), 3u);  // 0.5, 1.0, 1.5 (the end points are never minima)
  EXPECT_NEAR(kb[0], 0.5, 1e-12);
  EXPECT_NEAR(kb[1], 1.0, 1e-12);
  EXPECT_NEAR(kb[2], 1.5, 1e-12);
}

TEST(motion_metrics_test, flat_stops_count_once_at_their_centre) {
  // The root moves, holds still for frames 10..14, then moves on: one beat at frame 12.
  ClipJoints j = clip_joints(translating_clip(10, 25,
                                              [](double t) {
                                                const double k = std::round(t * 10);
                                                const double x = k < 10 ? k : (k <= 14 ? 10 : k - 4);
                                                return Vec3{0.1 * x, 1, 0};
                                              }),
                             10, "clip");
  std::vector<double> kb = kinematic_beats_s(j);
  ASSERT_EQ(kb.size(), 1u);
  EXPECT_NEAR(kb[0], 1.2, 1e-12);
}

TEST(motion_metrics_test, bc_is_one_when_every_music_beat_has_a_kinematic_beat) {
  MotionClip m = stopping_clip(60, 2.0, 0.5);
  ClipJoints j = clip_joints(m, 60, "clip");
  EXPECT_NEAR(beat_consistency(kinematic_beats_s(j), {0.5, 1.0, 1.5}, 0.05, 2.0), 1.0, 1e-12);
  // Through the row, at 60 and at 30 fps (sigma in seconds holds at any fps).
  for (double fps : {60.0, 30.0}) {
    MetricsOptions o;
    o.fps = fps;
    std::vector<EvalClip> set = {eval_clip("a", m, {0.5, 1.0, 1.5}),
                                 eval_clip("b", m, {0.5, 1.5})};
    EXPECT_NEAR(compute_ground_truth_row(set, o).bc, 1.0, 1e-12) << fps << " fps";
  }
}

TEST(motion_metrics_test, bc_is_lower_when_the_beats_are_shifted) {
  ClipJoints j = clip_joints(stopping_clip(60, 2.0, 0.5), 60, "clip");
  const auto kb = kinematic_beats_s(j);
  // Shift by sigma: exp(-1/2); by 2 sigma: exp(-2).
  EXPECT_NEAR(beat_consistency(kb, {0.55, 1.05, 1.55}, 0.05, 2.0), std::exp(-0.5), 1e-12);
  EXPECT_NEAR(beat_consistency(kb, {0.4, 0.9, 1.4}, 0.05, 2.0), std::exp(-2.0), 1e-12);
  // Halfway between kinematic beats (0.25 s away): exp(-12.5).
  EXPECT_NEAR(beat_consistency(kb, {0.75}, 0.05, 2.0), std::exp(-12.5), 1e-15);
  // Music beats outside the motion are not counted; none left: undefined.
  EXPECT_NEAR(beat_consistency(kb, {0.5, 5.0}, 0.05, 2.0), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(beat_consistency(kb, {5.0}, 0.05, 2.0)));
  // No kinematic beat at all: every music beat scores 0.
  EXPECT_EQ(beat_consistency({}, {0.5, 1.0}, 0.05, 2.0), 0.0);
}

// ---- BAS (Bailando) ----

TEST(motion_metrics_test, gaussian_filter_reflect_by_hand) {
  // A constant stays constant; an impulse gives the normalised kernel; a ramp keeps its
  // interior values (the kernel is symmetric).
  std::vector<double> c(30, 2.5);
  for (double v : gaussian_filter_reflect(c, 5)) EXPECT_NEAR(v, 2.5, 1e-12);
  std::vector<double> imp(81, 0.0);
  imp[40] = 1;
  auto g = gaussian_filter_reflect(imp, 2);
  double norm = 0;
  for (int k = -8; k <= 8; ++k) norm += std::exp(-0.5 * k * k / 4.0);
  EXPECT_NEAR(g[40], 1 / norm, 1e-15);
  EXPECT_NEAR(g[43], std::exp(-0.5 * 9 / 4.0) / norm, 1e-15);
  EXPECT_EQ(g[49], 0.0);  // radius int(4 * 2 + 0.5) = 8
  // Reflect mode: x[-1] = x[0]. For [1, 0, 0, ...] with sigma 0.5 (radius 2):
  // out[0] = w0 * 1 + w1 * x[-1] (= 1) + w2 * x[-2] (= 0).
  std::vector<double> e(10, 0.0);
  e[0] = 1;
  auto h = gaussian_filter_reflect(e, 0.5);
  const double w0 = 1, w1 = std::exp(-2.0), w2 = std::exp(-8.0), s = w0 + 2 * w1 + 2 * w2;
  EXPECT_NEAR(h[0], (w0 + w1) / s, 1e-15);
  EXPECT_NEAR(h[1], (w1 + w2) / s, 1e-15);
}

TEST(motion_metrics_test, gaussian_filter_matches_scipy) {
  if (!std::filesystem::exists("/usr/bin/python3") ||
      df::test::run_program({"/usr/bin/python3", "-c", "import scipy.ndimage"}).exit_code != 0) {
    GTEST_SKIP() << "/usr/bin/python3 lacks scipy";
  }
  std::vector<double> x;
  std::string list;
  for (int i = 0; i < 37; ++i) {
    x.push_back(std::sin(0.7 * i) + 0.05 * i * i * (i % 3 == 0 ? 1 : -0.5));
    char buf[40];
    std::snprintf(buf, sizeof buf, "%s%.17g", i ? "," : "", x.back());
    list += buf;
  }
  auto r = df::test::run_program(
      {"/usr/bin/python3", "-c",
       "import numpy as np, scipy.ndimage as nd\nx = np.array([" + list +
           "])\nfor s in (5.0, 1.3, 30.0):\n  print(' '.join(repr(float(v)) for v in "
           "nd.gaussian_filter(x, s)))"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream is(r.out);
  for (double sigma : {5.0, 1.3, 30.0}) {
    auto ours = gaussian_filter_reflect(x, sigma);
    for (size_t i = 0; i < x.size(); ++i) {
      double v = 0;
      is >> v;
      EXPECT_NEAR(ours[i], v, 1e-12) << "sigma " << sigma << " i " << i;
    }
  }
}

TEST(motion_metrics_test, bas_is_one_on_the_music_beat_frames_and_lower_when_shifted) {
  // Bailando's forward-difference speed v[t] sits at t + 1/2 frame: a stop at 30.5 frames
  // (phase 0.5 frame) is a strict minimum at index 30, 60, 90 at 60 fps.
  ClipJoints j = clip_joints(stopping_clip(60, 2.0, 0.5, 0.5 / 60), 60, "clip");
  EXPECT_NEAR(beat_align_score(j, {0.5, 1.0, 1.5}, false), 1.0, 1e-12);
  // Music beats 3 frames late: exp(-9 / 18).
  EXPECT_NEAR(beat_align_score(j, {0.55, 1.05, 1.55}, false), std::exp(-0.5), 1e-12);
  // A beat past the clip is dropped; none left: undefined.
  EXPECT_NEAR(beat_align_score(j, {0.5, 3.0}, false), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(beat_align_score(j, {3.0}, false)));
  // Standing still: no motion beat, the beats score 0.
  ClipJoints still =
      clip_joints(translating_clip(60, 121, [](double) { return Vec3{0, 1, 0}; }), 60, "still");
  EXPECT_EQ(beat_align_score(still, {0.5, 1.0}, false), 0.0);
}

// ---- Kinetic and geometric features ----

TEST(motion_metrics_test, kinetic_features_by_hand) {
  // 10 fps, 5 frames, root at (0.1 t_frames, 0, 0): average velocity (1, 0, 0) m/s, so KE_h = 1
  // and KE_v = 0 for every joint; corrected EE = 0. With the reference's bug, for the root
  // (zero-start position 0.1 m per frame): (v2 - v1) / dt = 9 m for frame m = i + k in 1..3,
  // so a_i = 18, 18, 18, 22.5 for i = 1..4 and EE = 19.125.
  ClipJoints j = clip_joints(translating_clip(10, 5, [](double t) { return Vec3{t, 0, 0}; }), 10,
                             "clip");
  auto fixed = kinetic_features(j, true);
  auto buggy = kinetic_features(j, false);
  ASSERT_EQ(fixed.size(), 72u);
  for (int k = 0; k < 24; ++k) {
    EXPECT_NEAR(fixed[3 * k + 0], 1.0, 1e-12);
    EXPECT_NEAR(fixed[3 * k + 1], 0.0, 1e-12);
    EXPECT_NEAR(fixed[3 * k + 2], 0.0, 1e-9);
    EXPECT_NEAR(buggy[3 * k + 0], 1.0, 1e-12);
  }
  EXPECT_NEAR(buggy[2], 19.125, 1e-9);
}

TEST(motion_metrics_test, geometric_features_by_hand) {
  // The rest pose moving along x at 0.45 m/s, 60 fps. fast(root, 2.3 hl) with hl = 0.256838:
  // the reference's 1/120 s per frame doubles the speed: 0.9 > 0.5907 -> 1 on every frame;
  // corrected 0.45 < 0.5907 -> 0. fast(wrist, 2.5 hl = 0.6421): 0.9 -> 1; corrected 0.
  // Standing straight: the elbow angles are 180 degrees (not in (0, 110)) -> 0, the neck-root
  // axis is vertical (not in (70, 110)) -> 0.
  ClipJoints j = clip_joints(translating_clip(60, 31, [](double t) { return Vec3{0.45 * t, 1, 0}; }),
                             60, "clip");
  auto q = geometric_features(j, false);
  auto c = geometric_features(j, true);
  ASSERT_EQ(q.size(), 32u);
  EXPECT_EQ(q[31], 1.0);
  EXPECT_EQ(c[31], 0.0);
  EXPECT_EQ(q[12], 1.0);
  EXPECT_EQ(q[13], 1.0);
  EXPECT_EQ(c[12], 0.0);
  EXPECT_EQ(q[6], 0.0);
  EXPECT_EQ(q[28], 0.0);
  for (double v : q) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
}

TEST(motion_metrics_test, standardized_fid_and_diversity_by_hand) {
  // Reference {0}, {2}: mean 1, std 1; standardised -1, 1; their mean distance 2.
  EXPECT_NEAR(standardized_diversity({{0}, {2}}, {{0}, {2}}), 2.0, 1e-9);
  EXPECT_NEAR(standardized_diversity({{0}, {2}, {1}}, {{0}, {2}}), (2.0 + 1.0 + 1.0) / 3, 1e-9);
  EXPECT_NEAR(standardized_fid({{0}, {2}}, {{0}, {2}}, 1e-6), 0.0, 1e-9);
  // Generated shifted by 1 (one reference std): FD = 1.
  EXPECT_NEAR(standardized_fid({{1}, {3}}, {{0}, {2}}, 1e-6), 1.0, 1e-9);
  EXPECT_TRUE(std::isnan(standardized_fid({{1}}, {{0}, {2}}, 1e-6)));
}

// ---- Foot skating, jerk ----

TEST(motion_metrics_test, foot_skating_by_hand) {
  // The rest pose stands with both feet in contact (ankles 6 cm, toes 0 cm above the ground).
  auto at = [](double speed_m_per_s) {
    return clip_joints(translating_clip(30, 11, [=](double t) { return Vec3{speed_m_per_s * t, 1, 0}; }),
                       30, "clip");
  };
  FootSkating still = foot_skating(at(0.0), false, 0.3);
  EXPECT_EQ(still.left_ratio, 0.0);
  EXPECT_EQ(still.right_ratio, 0.0);
  // 1 m/s along x: |mean(v_x, v_z)| = 0.5 m/s > 0.3: every frame but the last slides (10 / 11).
  FootSkating fast = foot_skating(at(1.0), false, 0.3);
  EXPECT_NEAR(fast.left_ratio, 10.0 / 11.0, 1e-12);
  EXPECT_NEAR(fast.right_ratio, 10.0 / 11.0, 1e-12);
  // 0.4 m/s: the reference's mean halves it to 0.2 (no sliding); the corrected norm slides.
  EXPECT_EQ(foot_skating(at(0.4), false, 0.3).left_ratio, 0.0);
  EXPECT_NEAR(foot_skating(at(0.4), true, 0.3).left_ratio, 10.0 / 11.0, 1e-12);
  // Flying feet (a jump after frame 0): never in contact after frame 0.
  ClipJoints jump = clip_joints(
      translating_clip(30, 11, [](double t) { return Vec3{2 * t, t > 0 ? 1.5 : 1.0, 0}; }), 30, "j");
  EXPECT_NEAR(foot_skating(jump, false, 0.3).left_ratio, 1.0, 1e-12);  // 1 sliding / 1 contact
}

TEST(motion_metrics_test, mean_jerk_by_hand) {
  // x = t^3: the third derivative is 6 m/s^3 everywhere, and the third difference is exact.
  ClipJoints j = clip_joints(translating_clip(20, 12, [](double t) { return Vec3{t * t * t, 1, 0}; }),
                             20, "clip");
  long long n = 0;
  EXPECT_NEAR(mean_jerk(j, &n), 6.0, 1e-6);
  EXPECT_EQ(n, 9 * 24);
  ClipJoints lin = clip_joints(translating_clip(20, 12, [](double t) { return Vec3{t, 1, 0}; }),
                               20, "clip");
  EXPECT_NEAR(mean_jerk(lin), 0.0, 1e-6);
}

// ---- Rows ----

std::vector<EvalClip> dancing_set(int n, double fps, int frames) {
  std::vector<EvalClip> s;
  for (int i = 0; i < n; ++i) {
    s.push_back(eval_clip("clip" + std::to_string(i), dancing_clip(fps, frames, 0.7 * i),
                          {0.5, 1.0, 1.5, 2.0}));
  }
  return s;
}

TEST(motion_metrics_test, identical_motions_give_zero_distances) {
  auto set = dancing_set(4, 60, 150);
  MetricsRow row = compute_metrics_row("same", set, set);
  EXPECT_NEAR(row.npss, 0.0, 1e-12);
  EXPECT_NEAR(row.pfd, 0.0, 1e-8);
  EXPECT_NEAR(row.vfd, 0.0, 1e-8);
  EXPECT_NEAR(row.fid_k, 0.0, 1e-8);
  EXPECT_NEAR(row.fid_g, 0.0, 1e-8);
  MetricsRow gt = compute_ground_truth_row(set);
  EXPECT_EQ(gt.name, "ground_truth");
  EXPECT_TRUE(std::isnan(gt.npss));
  EXPECT_TRUE(std::isnan(gt.fid_k));
  EXPECT_DOUBLE_EQ(row.div_k, gt.div_k);
  EXPECT_DOUBLE_EQ(row.pvar, gt.pvar);
  EXPECT_DOUBLE_EQ(row.bc, gt.bc);
  EXPECT_GT(row.pvar, 0.0);
  EXPECT_GT(row.div_k, 0.0);
  EXPECT_GE(row.bc, 0.0);
  EXPECT_LE(row.bc, 1.0);
  EXPECT_GT(row.jerk, 0.0);
}

TEST(motion_metrics_test, a_translated_copy_changes_only_what_sees_world_position) {
  // Shifting every reference clip by a constant (3, 0, -2) m: zero-start and root-relative
  // features are unchanged, so NPSS, PFD, VFD, FID_k and FID_g stay 0.
  auto gen = dancing_set(3, 60, 120);
  auto ref = gen;
  for (auto& c : ref)
    for (auto& f : c.motion.frames) f.root_translation_m += Vec3{3, 0, -2};
  MetricsRow row = compute_metrics_row("shifted", gen, ref);
  EXPECT_NEAR(row.npss, 0.0, 1e-10);
  EXPECT_NEAR(row.pfd, 0.0, 1e-8);
  EXPECT_NEAR(row.vfd, 0.0, 1e-8);
  EXPECT_NEAR(row.fid_k, 0.0, 1e-6);
  EXPECT_NEAR(row.fid_g, 0.0, 1e-8);
  // A different dance is farther away.
  auto other = gen;
  for (size_t i = 0; i < other.size(); ++i) other[i].motion = dancing_clip(60, 120, 2.0 + i, 0.9);
  MetricsRow far = compute_metrics_row("other", other, gen);
  EXPECT_GT(far.npss, 0.01);
  EXPECT_GT(far.pfd, 1e-3);
  EXPECT_GT(far.vfd, 1e-3);
}

TEST(motion_metrics_test, clips_are_resampled_to_the_stated_fps) {
  // A 30-fps copy of a 60-fps clip evaluated at 60 fps matches it closely.
  MotionClip m60 = dancing_clip(60, 121, 0.3);
  MotionClip m30 = m60.resampled(30);
  ClipJoints a = clip_joints(m60, 60, "a"), b = clip_joints(m30, 60, "b");
  EXPECT_EQ(a.num_frames(), 121);
  EXPECT_EQ(b.num_frames(), 121);
  EXPECT_EQ(b.fps, 60.0);
}

TEST(motion_metrics_test, bad_input_is_rejected) {
  auto set = dancing_set(2, 60, 60);
  EXPECT_THROW(compute_metrics_row("x", set, dancing_set(3, 60, 60)), df::Error);
  EXPECT_THROW(compute_metrics_row("x", {}, {}), df::Error);
  MetricsOptions o;
  o.fps = 0;
  EXPECT_THROW(compute_metrics_row("x", set, set, o), df::Error);
  auto shortset = set;
  shortset[1].motion.frames.resize(2);
  try {
    compute_metrics_row("x", shortset, set);
    FAIL() << "a 2-frame clip was accepted";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("clip1"), std::string::npos) << e.what();
  }
}

// ---- JSON ----

TEST(motion_metrics_test, json_round_trip_with_units_and_nulls) {
  df::test::TempDir dir;
  MetricsReport rep;
  rep.options.fps = 30;
  rep.options.kinetic_corrected = true;
  MetricsRow a;
  a.name = "ground_truth";
  a.npss = std::nan("");
  a.bc = 0.75;
  MetricsRow b;
  b.name = "danceformer";
  b.npss = 8.03;
  b.pfd = 114.03;
  b.jerk = 12.5;
  rep.rows = {a, b};
  write_metrics_json(dir / "m.json", rep);
  const std::string text = df::test::read_text(dir / "m.json");
  EXPECT_NE(text.find("\"fps\": 30"), std::string::npos) << text;
  EXPECT_NE(text.find("\"units\""), std::string::npos);
  EXPECT_NE(text.find("\"npss\": null"), std::string::npos);
  EXPECT_NE(text.find("\"foot_skating\""), std::string::npos);
  MetricsReport back = read_metrics_json(dir / "m.json");
  EXPECT_EQ(back.options.fps, 30.0);
  EXPECT_TRUE(back.options.kinetic_corrected);
  ASSERT_EQ(back.rows.size(), 2u);
  EXPECT_EQ(back.rows[1].name, "danceformer");
  EXPECT_DOUBLE_EQ(back.rows[1].pfd, 114.03);
  EXPECT_TRUE(std::isnan(back.rows[0].npss));
  EXPECT_DOUBLE_EQ(back.rows[0].bc, 0.75);
  const std::string table = format_metrics_table(back);
  EXPECT_NE(table.find("danceformer"), std::string::npos);
  EXPECT_NE(table.find("fps: 30"), std::string::npos);
  EXPECT_NE(table.find("114.0300"), std::string::npos) << table;
}

TEST(motion_metrics_test, json_reader_names_the_file_and_the_problem) {
  df::test::TempDir dir;
  df::test::write_text(dir / "bad.json", "{\"fps\": 60, \"rows\": [{\"name\": \"x\"}]}");
  try {
    read_metrics_json(dir / "bad.json");
    FAIL();
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("npss"), std::string::npos) << e.what();
  }
  df::test::write_text(dir / "junk.json", "{not json");
  EXPECT_THROW(read_metrics_json(dir / "junk.json"), df::Error);
  EXPECT_THROW(read_metrics_json(dir / "missing.json"), df::Error);
}

}  // namespace
}  // namespace df::eval

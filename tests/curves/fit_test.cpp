#include "curves/fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/error.h"
#include "curve_fixtures.h"
#include "test_util.h"

using namespace df::curves;
using df::motion::MotionClip;
using df::motion::Pose;

namespace {

// Curves whose beats lie on frames of `fps`, so the fitted key poses are the true keys.
RawCurves curves_on_frames(std::mt19937& rng, double fps, int beats, df::test::RandomCurveSpec spec) {
  spec.num_beats = beats;
  RawCurves raw = df::test::random_curves(rng, spec);
  for (auto& t : raw.beat_times_s) t = std::round(t * fps) / fps;
  return raw;
}

// A smooth, dance-like motion: sums of sinusoids per channel.
MotionClip synthetic_motion(double fps, double seconds, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  MotionClip clip;
  clip.fps = fps;
  const int n = static_cast<int>(seconds * fps) + 1;
  struct Wave { double amp, freq, phase; };
  std::vector<std::array<Wave, 3>> waves(3 + 3 * df::motion::kNumJoints);
  for (auto& w : waves)
    for (auto& x : w) x = {U(rng), 0.1 + 1.0 * U(rng), 6.283 * U(rng)};
  auto channel = [&](int i, double t) {
    double v = 0;
    for (const auto& w : waves[i]) v += w.amp * std::sin(6.283 * w.freq * t + w.phase);
    return v;
  };
  for (int f = 0; f < n; ++f) {
    const double t = f / fps;
    Pose p;
    p.root_translation_m = {0.3 * channel(0, t), 0.9 + 0.05 * channel(1, t), 0.3 * channel(2, t)};
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      const df::motion::Vec3 aa{0.3 * channel(3 + 3 * j, t), 0.3 * channel(4 + 3 * j, t),
                                0.3 * channel(5 + 3 * j, t)};
      p.local_rotations[j] = df::motion::from_axis_angle(aa);
    }
    clip.frames.push_back(p);
  }
  return clip;
}

std::vector<double> beat_grid(double start_s, double period_s, double end_s) {
  std::vector<double> b;
  for (double t = start_s; t <= end_s + 1e-9; t += period_s) b.push_back(t);
  return b;
}

}  // namespace

// Motion sampled from known curves (beats on frames, 100 fps). The root curves are not
// normalised, so their parameters are identifiable: the fit must find them. The problem is not
// convex (docs/CURVES.md): from the default start point Levenberg-Marquardt finds the exact
// parameters for this seed; for other seeds it can stop in a nearby local minimum whose curve is
// still within a millimetre (checked below over several seeds).
TEST(fit_test, recovers_known_parameters_from_sampled_curves) {
  const double fps = 100;
  df::test::RandomCurveSpec spec;
  spec.tcb_range = 0.5;
  spec.u1_lo = 0.25;
  spec.u1_hi = 0.4;
  spec.u2_lo = 0.6;
  spec.u2_hi = 0.75;
  spec.d_range = 0.03;
  spec.min_interval_s = 0.5;
  spec.max_interval_s = 0.6;
  FitOptions opt;
  opt.max_iterations = 150;
  opt.relative_tolerance = 1e-12;
  for (unsigned seed : {3u, 5u}) {
    std::mt19937 rng(seed);
    spec.num_beats = 6;
    const RawCurves truth = curves_on_frames(rng, fps, 6, spec);
    const Curves truth_curves(truth);
    const MotionClip clip = truth_curves.sample(fps);
    FitStats stats;
    const RawCurves fit = fit_curves(clip, truth.beat_times_s, opt, &stats);
    ASSERT_EQ(fit.validation_error(), "");
    // The key poses are the motion at the beats.
    for (int k = 0; k < truth.num_keys(); ++k) {
      EXPECT_TRUE(df::test::near(fit.key_poses[k].root_translation_m,
                                 truth.key_poses[k].root_translation_m, 1e-9));
    }
    for (int k = 0; k < truth.num_segments(); ++k) {
      for (int c = 0; c < 3; ++c) {
        const TcbParams& a = truth.segments[k][c];
        const TcbParams& b = fit.segments[k][c];
        EXPECT_NEAR(a.tension, b.tension, 1e-3) << "seed " << seed << " segment " << k << " curve " << c;
        EXPECT_NEAR(a.continuity, b.continuity, 1e-3) << "seed " << seed << " segment " << k;
        EXPECT_NEAR(a.bias, b.bias, 1e-3) << "seed " << seed << " segment " << k;
        EXPECT_NEAR(a.u1, b.u1, 1e-4) << "seed " << seed << " segment " << k;
        EXPECT_NEAR(a.u2, b.u2, 1e-4) << "seed " << seed << " segment " << k;
        EXPECT_NEAR(a.d1, b.d1, 1e-5) << "seed " << seed << " segment " << k;
        EXPECT_NEAR(a.d2, b.d2, 1e-5) << "seed " << seed << " segment " << k;
      }
    }
    const ReconstructionError e = curves_error(clip, Curves(fit));
    EXPECT_LT(e.root_max_mm, 1e-2);
    // Rotation curves are normalised per sample, so they are fitted, not recovered exactly.
    EXPECT_LT(e.rotation_max_deg, 0.5);
    EXPECT_LT(stats.final_cost, stats.initial_cost);
  }
  // Other seeds: local minima at worst, still close.
  for (unsigned seed : {1u, 4u}) {
    std::mt19937 rng(seed);
    const RawCurves truth = curves_on_frames(rng, fps, 6, spec);
    const MotionClip clip = Curves(truth).sample(fps);
    const ReconstructionError e =
        curves_error(clip, Curves(fit_curves(clip, truth.beat_times_s, opt)));
    EXPECT_LT(e.root_max_mm, 1.0) << "seed " << seed;
  }
}

TEST(fit_test, tcb_beats_linear_and_catmull_rom_on_smooth_motion) {
  const MotionClip clip = synthetic_motion(25, 12, 3);
  const std::vector<double> beats = beat_grid(0.3, 0.5, 11.8);
  FitStats s1, s2;
  const RawCurves tcb = fit_curves(clip, beats, {}, &s1);
  FitOptions cr_opt;
  cr_opt.fit_tcb = false;
  const RawCurves cr = fit_curves(clip, beats, cr_opt, &s2);
  for (const auto& seg : cr.segments) {
    for (const auto& p : seg) {
      ASSERT_EQ(p.tension, 0.0);
      ASSERT_EQ(p.continuity, 0.0);
      ASSERT_EQ(p.bias, 0.0);
    }
  }
  const ReconstructionError e_tcb = curves_error(clip, Curves(tcb));
  const ReconstructionError e_cr = curves_error(clip, Curves(cr));
  const ReconstructionError e_lin = linear_error(clip, beats);
  EXPECT_EQ(e_tcb.num_frames, e_lin.num_frames);
  EXPECT_LT(e_tcb.fk_mean_mm, e_cr.fk_mean_mm);
  EXPECT_LT(e_cr.fk_mean_mm, e_lin.fk_mean_mm);
  EXPECT_LT(e_tcb.rotation_mean_deg, e_lin.rotation_mean_deg);
  EXPECT_LT(e_tcb.fk_mean_mm, 10.0);
  EXPECT_LE(s1.final_cost, s1.initial_cost);
}

TEST(fit_test, bad_input_gets_clear_errors) {
  const MotionClip clip = synthetic_motion(25, 4, 1);  // 0 .. 4 s
  auto message = [&](const MotionClip& c, const std::vector<double>& beats) -> std::string {
    try {
      fit_curves(c, beats);
    } catch (const df::Error& e) {
      EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(message(clip, {1.0}).find("at least 2 beats"), std::string::npos);
  EXPECT_NE(message(clip, {}).find("at least 2 beats"), std::string::npos);
  EXPECT_NE(message(clip, {1.0, 0.5, 2.0}).find("not strictly increasing"), std::string::npos);
  EXPECT_NE(message(clip, {1.0, 1.0}).find("not strictly increasing"), std::string::npos);
  EXPECT_NE(message(clip, {1.0, 4.5}).find("outside the motion's time span"), std::string::npos);
  EXPECT_NE(message(clip, {-0.5, 1.0}).find("outside the motion's time span"), std::string::npos);
  EXPECT_NE(message(clip, {1.0, std::nan("")}).find("not finite"), std::string::npos);
  MotionClip bad = clip;
  bad.frames[10].local_rotations[3].x = std::nan("");
  EXPECT_NE(message(bad, {1.0, 2.0}).find("motion"), std::string::npos);
  bad = clip;
  bad.frames[3].root_translation_m.z = INFINITY;
  EXPECT_NE(message(bad, {1.0, 2.0}), "no error");
  // Names the sources it was given.
  try {
    check_fit_input(clip, {1.0, 9.0}, "dance.json", "beats.txt");
    ADD_FAILURE();
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("beats.txt: "), std::string::npos) << e.what();
  }
}

TEST(fit_test, key_poses_are_the_motion_at_the_beats) {
  const MotionClip clip = synthetic_motion(25, 4, 2);
  const std::vector<double> beats = {0.4, 1.0, 1.62, 3.96};
  const auto keys = key_poses_at(clip, beats);
  ASSERT_EQ(keys.size(), beats.size());
  // On a frame: exactly that frame.
  EXPECT_TRUE(df::test::near(keys[1].root_translation_m, clip.frames[25].root_translation_m, 1e-12));
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    EXPECT_TRUE(df::test::same_rotation(keys[1].local_rotations[j], clip.frames[25].local_rotations[j],
                                        1e-12));
  }
  // Between frames: close to the motion's own interpolation.
  const Pose p = clip.sample(1.62);
  EXPECT_TRUE(df::test::near(keys[2].root_translation_m, p.root_translation_m, 1e-12));
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    EXPECT_TRUE(df::test::same_rotation(keys[2].local_rotations[j], p.local_rotations[j], 1e-3));
  }
  // Sign-canonicalised along the keys.
  for (size_t k = 1; k < keys.size(); ++k)
    for (int j = 0; j < df::motion::kNumJoints; ++j)
      EXPECT_GE(df::motion::dot(keys[k - 1].local_rotations[j], keys[k].local_rotations[j]), 0.0);
}

TEST(fit_test, single_segment_and_threads_agree) {
  const MotionClip clip = synthetic_motion(30, 3, 5);
  const std::vector<double> beats = {0.5, 1.3};
  FitOptions one;
  one.num_threads = 1;
  FitOptions many;
  many.num_threads = 3;
  const RawCurves a = fit_curves(clip, beats, one), b = fit_curves(clip, beats, many);
  ASSERT_EQ(a.num_segments(), 1);
  for (int c = 0; c < kNumCurves; ++c) {
    EXPECT_EQ(a.segments[0][c].d1, b.segments[0][c].d1);
    EXPECT_EQ(a.segments[0][c].u2, b.segments[0][c].u2);
  }
  EXPECT_LT(curves_error(clip, Curves(a)).fk_mean_mm, linear_error(clip, beats).fk_mean_mm);
}

// Single-frame glitches (a joint twisted by ~150 degrees for one frame, as the retargeted Dance
// with Melody data has them) pull a least-squares fit away from the motion around them; the
// Huber loss (the default) keeps the fit on the clean frames.
TEST(fit_test, huber_loss_keeps_single_frame_glitches_from_pulling_the_fit) {
  const MotionClip clean = synthetic_motion(25, 12, 7);
  MotionClip glitchy = clean;
  std::vector<bool> glitch(clean.num_frames(), false);
  for (int f = 20; f < clean.num_frames() - 5; f += 37) {
    for (int j : {1, 4, 7}) {  // L_Hip, L_Knee, L_Ankle
      auto& q = glitchy.frames[f].local_rotations[j];
      q = df::motion::normalized(df::motion::from_axis_angle(df::motion::Vec3{0, 2.6, 0}) * q);
    }
    glitch[f] = true;
  }
  const std::vector<double> beats = beat_grid(0.3, 0.6, 11.7);
  FitOptions ls;
  ls.huber_k = 0;
  FitOptions robust;  // default
  ASSERT_GT(robust.huber_k, 0.0);
  const Curves c_ls(fit_curves(glitchy, beats, ls)), c_rb(fit_curves(glitchy, beats, robust));
  // Errors against the clean motion on the frames that were not glitched.
  auto clean_error = [&](const Curves& c) {
    MotionClip ref = clean;
    for (int f = 0; f < ref.num_frames(); ++f)
      if (glitch[f]) ref.frames[f] = c.pose_at(f / ref.fps);  // excluded: zero error there
    return curves_error(ref, c).fk_mean_mm;
  };
  const double e_ls = clean_error(c_ls), e_rb = clean_error(c_rb);
  const double e_clean = curves_error(clean, Curves(fit_curves(clean, beats, robust))).fk_mean_mm;
  EXPECT_LT(e_rb, 0.7 * e_ls) << "least squares " << e_ls << " mm, Huber " << e_rb << " mm";
  EXPECT_LT(e_rb, e_clean + 1.0) << "Huber " << e_rb << " mm, fit of the clean motion " << e_clean;
}

#include "curves/tcb.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <random>

#include "base/error.h"
#include "curve_fixtures.h"
#include "test_util.h"

using namespace df::curves;
using df::motion::Pose;
using df::motion::Quat;
using df::motion::Vec3;

namespace {

// Left and right derivatives by central-free one-sided differences.
double left_derivative(const Curves& c, int curve, double t, double h = 1e-6) {
  return (c.value(curve, t) - c.value(curve, t - h)) / h;
}
double right_derivative(const Curves& c, int curve, double t, double h = 1e-6) {
  return (c.value(curve, t + h) - c.value(curve, t)) / h;
}

}  // namespace

TEST(tcb_test, curve_passes_exactly_through_every_knot) {
  std::mt19937 rng(7);
  const RawCurves raw = df::test::random_curves(rng);
  const Curves curves(raw);
  for (int k = 0; k < raw.num_segments(); ++k) {
    const double tau0 = raw.beat_times_s[k], tau1 = raw.beat_times_s[k + 1];
    for (int c = 0; c < kNumCurves; ++c) {
      const TcbParams& p = raw.segments[k][c];
      const double v0 = curves.key_value(c, k), v1 = curves.key_value(c, k + 1);
      // K1, K2 as the design defines them: w = lerp + d at tau_k + u D.
      const double t1 = tau0 + p.u1 * (tau1 - tau0), t2 = tau0 + p.u2 * (tau1 - tau0);
      EXPECT_NEAR(curves.value(c, tau0), v0, 1e-12) << curve_name(c);
      EXPECT_NEAR(curves.value(c, t1), v0 + (v1 - v0) * p.u1 + p.d1, 1e-12) << curve_name(c);
      EXPECT_NEAR(curves.value(c, t2), v0 + (v1 - v0) * p.u2 + p.d2, 1e-12) << curve_name(c);
      EXPECT_NEAR(curves.value(c, tau1), v1, 1e-12) << curve_name(c);
    }
  }
  // The poses at the beats are the key poses.
  for (int k = 0; k < raw.num_keys(); ++k) {
    const Pose p = curves.pose_at(raw.beat_times_s[k]);
    EXPECT_TRUE(df::test::near(p.root_translation_m, raw.key_poses[k].root_translation_m, 1e-12));
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      EXPECT_TRUE(df::test::same_rotation(p.local_rotations[j], raw.key_poses[k].local_rotations[j],
                                          1e-12));
    }
  }
}

TEST(tcb_test, continuous_everywhere_and_c1_where_continuity_is_zero) {
  std::mt19937 rng(11);
  df::test::RandomCurveSpec spec;
  spec.zero_continuity = true;
  RawCurves raw = df::test::random_curves(rng, spec);
  // Shared keys are C1 when both segments have c = 0 and the same t and b: give segments 2 and 3
  // the same (t, b) per curve.
  for (int c = 0; c < kNumCurves; ++c) {
    raw.segments[3][c].tension = raw.segments[2][c].tension;
    raw.segments[3][c].bias = raw.segments[2][c].bias;
  }
  const Curves curves(raw);
  int checked = 0;
  for (int k = 0; k < raw.num_segments(); ++k) {
    for (int c = 0; c < kNumCurves; ++c) {
      const SegmentKnots& s = curves.knots(k, c);
      for (int i = 1; i <= 2; ++i) {  // inner knots: C1 since c = 0
        EXPECT_NEAR(s.in_tan[i - 1], s.out_tan[i], 1e-12);
        EXPECT_NEAR(left_derivative(curves, c, s.time[i]), right_derivative(curves, c, s.time[i]),
                    1e-3 * (1 + std::abs(s.out_tan[i])));
        ++checked;
      }
    }
  }
  const double key = raw.beat_times_s[3];
  for (int c = 0; c < kNumCurves; ++c) {
    EXPECT_NEAR(curves.knots(2, c).in_tan[2], curves.knots(3, c).out_tan[0], 1e-12);
    EXPECT_NEAR(left_derivative(curves, c, key), right_derivative(curves, c, key),
                1e-3 * (1 + std::abs(curves.knots(3, c).out_tan[0])));
    // C0 at every key.
    for (int k = 1; k + 1 < raw.num_keys(); ++k) {
      const double t = raw.beat_times_s[k];
      EXPECT_NEAR(curves.value(c, t - 1e-9), curves.value(c, t + 1e-9), 1e-6);
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(tcb_test, nonzero_continuity_breaks_c1) {
  // The C1 test above can fail: with c != 0 the in and out tangents differ.
  std::mt19937 rng(12);
  RawCurves raw = df::test::random_curves(rng);
  for (auto& seg : raw.segments)
    for (auto& p : seg) p.continuity = 0.8;
  const Curves curves(raw);
  int broken = 0;
  for (int c = 0; c < kNumCurves; ++c) {
    const SegmentKnots& s = curves.knots(1, c);
    if (std::abs(s.in_tan[0] - s.out_tan[1]) > 1e-3) ++broken;
  }
  EXPECT_GT(broken, 90);
}

TEST(tcb_test, zero_tcb_with_uniform_spacing_is_catmull_rom) {
  RawCurves raw;
  std::mt19937 rng(3);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 6;
  raw = df::test::random_curves(rng, spec);
  for (int k = 0; k < raw.num_keys(); ++k) raw.beat_times_s[k] = 1.0 + 0.6 * k;
  for (auto& seg : raw.segments) {
    for (auto& p : seg) {
      p.tension = p.continuity = p.bias = 0;
      p.u1 = 1.0 / 3.0;
      p.u2 = 2.0 / 3.0;
    }
  }
  const Curves curves(raw);
  // The global knot sequence: uniform spacing h = 0.2 s.
  std::vector<std::pair<double, std::vector<double>>> knots;
  for (int k = 0; k < raw.num_segments(); ++k) {
    for (int i = 0; i < 3; ++i) {
      std::vector<double> v(kNumCurves);
      for (int c = 0; c < kNumCurves; ++c) v[c] = curves.knots(k, c).value[i];
      knots.emplace_back(curves.knots(k, 0).time[i], v);
    }
  }
  const double h = 0.2;
  std::mt19937 r2(5);
  std::uniform_real_distribution<double> U(0, 1);
  int checked = 0;
  for (size_t i = 1; i + 2 < knots.size(); ++i) {  // pieces with both neighbours
    for (int rep = 0; rep < 5; ++rep) {
      const double s = U(r2);
      const double t = knots[i].first + s * h;
      for (int c = 0; c < kNumCurves; ++c) {
        const double p0 = knots[i - 1].second[c], p1 = knots[i].second[c],
                     p2 = knots[i + 1].second[c], p3 = knots[i + 2].second[c];
        // ref: Catmull & Rom 1974, the uniform matrix form.
        const double cr = 0.5 * (2 * p1 + (-p0 + p2) * s + (2 * p0 - 5 * p1 + 4 * p2 - p3) * s * s +
                                 (-p0 + 3 * p1 - 3 * p2 + p3) * s * s * s);
        EXPECT_NEAR(curves.value(c, t), cr, 1e-12);
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 5000);
}

TEST(tcb_test, natural_end_conditions_have_zero_second_derivative) {
  std::mt19937 rng(21);
  const RawCurves raw = df::test::random_curves(rng);
  const Curves curves(raw);
  const int last = raw.num_segments() - 1;
  for (int c = 0; c < kNumCurves; ++c) {
    // Second derivative of the Hermite piece at its start / end (unit parameter form).
    const SegmentKnots& a = curves.knots(0, c);
    const double h0 = a.time[1] - a.time[0];
    const double acc0 =
        -6 * a.value[0] + 6 * a.value[1] - 4 * h0 * a.out_tan[0] - 2 * h0 * a.in_tan[0];
    const SegmentKnots& b = curves.knots(last, c);
    const double h2 = b.time[3] - b.time[2];
    const double acc1 =
        6 * b.value[2] - 6 * b.value[3] + 2 * h2 * b.out_tan[2] + 4 * h2 * b.in_tan[2];
    EXPECT_NEAR(acc0, 0.0, 1e-12) << curve_name(c);
    EXPECT_NEAR(acc1, 0.0, 1e-12) << curve_name(c);
    // Numerically too: the curvature near the ends tends to 0.
    const double t0 = curves.start_s(), e = 1e-4;
    const double num = (curves.value(c, t0 + 2 * e) - 2 * curves.value(c, t0 + e) +
                        curves.value(c, t0)) / (e * e);
    const double mid = (curves.value(c, a.time[1] - 2 * e) - 2 * curves.value(c, a.time[1] - e) +
                        curves.value(c, a.time[1])) / (e * e);
    EXPECT_LT(std::abs(num), 0.05 + 0.01 * std::abs(mid)) << curve_name(c);
  }
}

TEST(tcb_test, tension_one_gives_zero_inner_tangents) {
  std::mt19937 rng(4);
  RawCurves raw = df::test::random_curves(rng);
  for (auto& seg : raw.segments)
    for (auto& p : seg) p.tension = 1.0;
  const Curves curves(raw);
  for (int k = 0; k < raw.num_segments(); ++k) {
    for (int c = 0; c < kNumCurves; ++c) {
      EXPECT_EQ(curves.knots(k, c).out_tan[1], 0.0);
      EXPECT_EQ(curves.knots(k, c).in_tan[1], 0.0);
    }
  }
}

// An independent evaluator of glTF 2.0 CUBICSPLINE samplers (Specification Appendix C).
namespace {
template <typename T, typename Get>
double gltf_cubic(const df::motion::Track<T>& tr, double tc, Get comp) {
  const auto& ts = tr.times_s;
  if (tc <= ts.front()) return comp(tr.values[1]);
  if (tc >= ts.back()) return comp(tr.values[3 * (ts.size() - 1) + 1]);
  const size_t k = std::upper_bound(ts.begin(), ts.end(), tc) - ts.begin() - 1;
  const double td = ts[k + 1] - ts[k];
  const double t = (tc - ts[k]) / td;
  const double vk = comp(tr.values[3 * k + 1]), bk = comp(tr.values[3 * k + 2]);
  const double vk1 = comp(tr.values[3 * (k + 1) + 1]), ak1 = comp(tr.values[3 * (k + 1)]);
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * vk + td * (t3 - 2 * t2 + t) * bk + (-2 * t3 + 3 * t2) * vk1 +
         td * (t3 - t2) * ak1;
}
}  // namespace

TEST(tcb_test, cubicspline_keys_reproduce_the_curves_by_the_gltf_formula) {
  std::mt19937 rng(99);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 12;
  const RawCurves raw = df::test::random_curves(rng, spec);
  const Curves curves(raw);
  for (const bool float_times : {false, true}) {
  SCOPED_TRACE(float_times ? "single-precision key times" : "double-precision key times");
  const df::motion::Keyframes kf = curves.to_keyframes(float_times);
  EXPECT_EQ(kf.validation_error(), "");
  ASSERT_EQ(kf.root_translation_m.interpolation, df::motion::Interpolation::kCubicSpline);
  // A key at every knot: 1 + 3 components x 2 inner knots per segment + the keys (unless merged).
  EXPECT_EQ(kf.root_translation_m.num_keys(), raw.num_segments() * 7 + 1);
  EXPECT_EQ(kf.rotations[5].num_keys(), raw.num_segments() * 9 + 1);
  std::uniform_real_distribution<double> U(curves.start_s(), curves.end_s());
  double worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const double t = U(rng);
    const Pose ours = curves.pose_at(t);
    const Vec3 r{gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.x; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.y; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.z; })};
    worst = std::max(worst, df::motion::norm(r - ours.root_translation_m));
    ASSERT_TRUE(df::test::near(r, ours.root_translation_m, 1e-5)) << "t = " << t;
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      const auto& tr = kf.rotations[j];
      Quat q{gltf_cubic(tr, t, [](const Quat& v) { return v.x; }),
             gltf_cubic(tr, t, [](const Quat& v) { return v.y; }),
             gltf_cubic(tr, t, [](const Quat& v) { return v.z; }),
             gltf_cubic(tr, t, [](const Quat& v) { return v.w; })};
      q = df::motion::normalized(q);  // glTF: rotation results must be normalised
      const Quat& o = ours.local_rotations[j];
      const double err = std::max({std::abs(q.x - o.x), std::abs(q.y - o.y), std::abs(q.z - o.z),
                                   std::abs(q.w - o.w)});
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-5) << "joint " << j << " t = " << t;
    }
  }
  if (!float_times) {
    EXPECT_LT(worst, 1e-9);  // in double precision the keys are exact
  }
  if (float_times) {
    for (double t : kf.root_translation_m.times_s) EXPECT_EQ(t, static_cast<double>(static_cast<float>(t)));
  }
  // Before the first beat and after the last glTF clamps to the end keys, as we do.
  EXPECT_NEAR(gltf_cubic(kf.root_translation_m, 0.0, [](const Vec3& v) { return v.x; }),
              curves.pose_at(0.0).root_translation_m.x, 1e-12);
  }
}

TEST(tcb_test, cubicspline_keys_hold_in_single_precision_far_from_zero) {
  // Long dances: beats around 1000 s, where a float ulp is 6e-5 s, knots of different components
  // a few microseconds apart.
  std::mt19937 rng(42);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 10;
  spec.first_beat_s = 1000.0;
  RawCurves raw = df::test::random_curves(rng, spec);
  for (int c = 1; c < kNumCurves; ++c) {
    for (auto& seg : raw.segments) {
      seg[c].u1 = seg[0].u1 + 1e-6 * (c % 3);
      seg[c].u2 = seg[0].u2 - 1e-6 * (c % 2);
    }
  }
  const Curves curves(raw);
  const df::motion::Keyframes kf = curves.to_keyframes(true);
  EXPECT_EQ(kf.validation_error(), "");
  for (const auto& tr : kf.rotations) {
    for (size_t i = 1; i < tr.times_s.size(); ++i) {
      ASSERT_LT(static_cast<float>(tr.times_s[i - 1]), static_cast<float>(tr.times_s[i]));
    }
  }
  std::uniform_real_distribution<double> U(curves.start_s(), curves.end_s());
  for (int i = 0; i < 1000; ++i) {
    const double t = static_cast<float>(U(rng));
    const Pose ours = curves.pose_at(t);
    const Vec3 r{gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.x; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.y; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.z; })};
    ASSERT_TRUE(df::test::near(r, ours.root_translation_m, 1e-4)) << "t = " << t;
  }
}

TEST(tcb_test, sample_covers_zero_to_last_beat_at_any_fps) {
  std::mt19937 rng(1);
  const RawCurves raw = df::test::random_curves(rng);
  const Curves curves(raw);
  for (double fps : {24.0, 30.0, 60.0}) {
    const auto clip = curves.sample(fps);
    EXPECT_EQ(clip.fps, fps);
    EXPECT_EQ(clip.num_frames(), static_cast<int>(std::floor(curves.end_s() * fps + 1e-9)) + 1);
    EXPECT_EQ(clip.validation_error(), "");
    // Frame 0 is before the first beat: it holds the first key pose.
    EXPECT_TRUE(df::test::near(clip.frames[0].root_translation_m,
                               raw.key_poses[0].root_translation_m, 1e-12));
    const int f = clip.num_frames() / 2;
    EXPECT_TRUE(df::test::near(clip.frames[f].root_translation_m,
                               curves.pose_at(f / fps).root_translation_m, 1e-12));
  }
  EXPECT_THROW(curves.sample(0.0), df::Error);
  EXPECT_THROW(curves.sample(std::nan("")), df::Error);
}

TEST(tcb_test, validate_names_each_bad_field) {
  std::mt19937 rng(2);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 4;
  const RawCurves good = df::test::random_curves(rng, spec);
  ASSERT_EQ(good.validation_error(), "");
  struct Case {
    std::string expect;
    std::function<void(RawCurves&)> mutate;
  };
  const double nan = std::nan("");
  const std::vector<Case> cases = {
      {"at least 2 beats", [](RawCurves& r) { r.beat_times_s.resize(1); }},
      {"beat 1 time", [&](RawCurves& r) { r.beat_times_s[1] = nan; }},
      {"beat 0 time -1", [](RawCurves& r) { r.beat_times_s[0] = -1; }},
      {"not strictly increasing", [](RawCurves& r) { r.beat_times_s[2] = r.beat_times_s[1]; }},
      {"3 key poses", [](RawCurves& r) { r.key_poses.pop_back(); }},
      {"2 segments", [](RawCurves& r) { r.segments.pop_back(); }},
      {"key pose 1: root", [&](RawCurves& r) { r.key_poses[1].root_translation_m.y = nan; }},
      {"key pose 2: L_Knee rotation",
       [](RawCurves& r) { r.key_poses[2].local_rotations[4] = Quat{0, 0, 0, 2}; }},
      {"tension 1.5 is outside", [](RawCurves& r) { r.segments[0][5].tension = 1.5; }},
      {"continuity -1.01 is outside", [](RawCurves& r) { r.segments[1][0].continuity = -1.01; }},
      {"bias", [&](RawCurves& r) { r.segments[2][98].bias = nan; }},
      {"u1 0.005 is below", [](RawCurves& r) { r.segments[0][0].u1 = 0.005; }},
      {"u2 0.995 is above", [](RawCurves& r) { r.segments[0][0].u2 = 0.995; }},
      {"u2 0.4 is not above u1", [](RawCurves& r) {
         r.segments[0][0].u1 = 0.4;
         r.segments[0][0].u2 = 0.4;
       }},
      {"d1", [](RawCurves& r) { r.segments[1][7].d1 = INFINITY; }},
      {"d2", [&](RawCurves& r) { r.segments[1][7].d2 = nan; }},
  };
  for (const auto& c : cases) {
    RawCurves r = good;
    c.mutate(r);
    const std::string e = r.validation_error();
    EXPECT_NE(e.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in '" << e << "'";
    try {
      r.validate("x.json");
      ADD_FAILURE() << "validate did not throw for " << c.expect;
    } catch (const df::Error& err) {
      EXPECT_EQ(err.kind(), df::ErrorKind::kInput);
      EXPECT_NE(std::string(err.what()).find("x.json: invalid curves: "), std::string::npos);
    }
    EXPECT_THROW(Curves{r}, df::Error);
  }
  // Names the segment and curve.
  RawCurves r = good;
  r.segments[2][rotation_curve(18, 3)].tension = 2;
  EXPECT_NE(r.validation_error().find("segment 2 L_Elbow.rotation.w: tension 2"), std::string::npos)
      << r.validation_error();
}

TEST(tcb_test, mirrored_parameters_give_the_mirrored_motion) {
  // Mirroring the key poses (motion::mirrored) and the parameters (curves::mirrored) must give,
  // at every time, the mirror image of the original motion: the training set's mirrored dances
  // are then exact dances, not approximations.
  std::mt19937 rng(11);
  const RawCurves raw = df::test::random_curves(rng);
  RawCurves mir = raw;
  for (auto& k : mir.key_poses) k = df::motion::mirrored(k);
  for (auto& s : mir.segments) s = mirrored(s);
  const Curves a(raw), b(mir);
  for (double t = raw.beat_times_s.front(); t < raw.beat_times_s.back(); t += 0.037) {
    const Pose want = df::motion::mirrored(a.pose_at(t));
    const Pose got = b.pose_at(t);
    EXPECT_NEAR(got.root_translation_m.x, want.root_translation_m.x, 1e-9) << t;
    EXPECT_NEAR(got.root_translation_m.y, want.root_translation_m.y, 1e-9) << t;
    for (int j = 0; j < df::motion::kNumJoints; ++j)
      EXPECT_LT(df::motion::angle_between(got.local_rotations[j], want.local_rotations[j]), 1e-7) << t << " " << j;
  }
  // Mirroring twice is the identity.
  for (int c = 0; c < kNumCurves; ++c) {
    const TcbParams p = raw.segments[2][c], q = mirrored(mirrored(raw.segments[2]))[c];
    EXPECT_EQ(p.d1, q.d1);
    EXPECT_EQ(p.u2, q.u2);
  }
}

// The beat pulse (BeatPulse): the curves played on the warped clock w(t), the path unchanged,
// the poses at the pulse beats unchanged, slow on them (rate 1 - depth) and fast halfway (1 +
// depth), t itself outside the pulse beats; derivative() is d/dt of value() with the rate; the
// keyframes of a pulsed dance reproduce it by the glTF formula; bad pulses are refused.
TEST(tcb_test, a_beat_pulse_slows_the_curves_on_its_beats_along_the_same_path) {
  std::mt19937 rng(31);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 9;
  RawCurves raw = df::test::random_curves(rng, spec);
  const Curves plain(raw);
  // Pulse beats: every key and a beat halfway between keys (a grid of every 2nd beat), not
  // reaching the last key.
  for (int k = 0; k + 1 < raw.num_keys(); ++k) {
    raw.pulse.beat_times_s.push_back(raw.beat_times_s[k]);
    raw.pulse.beat_times_s.push_back((raw.beat_times_s[k] + raw.beat_times_s[k + 1]) / 2);
  }
  raw.pulse.depth = 0.4;
  ASSERT_EQ(raw.validation_error(), "");
  const Curves pulsed(raw);
  const BeatPulse& p = raw.pulse;
  const auto& b = p.beat_times_s;
  for (size_t i = 0; i < b.size(); ++i) {
    EXPECT_NEAR(p.curve_time_s(b[i]), b[i], 1e-12);
    // Eased in and out: the rate 1 and flat at the first and last pulse beat.
    const bool end = i == 0 || i + 1 == b.size();
    EXPECT_NEAR(p.curve_rate(b[i]), end ? 1.0 : 0.6, 1e-12) << i;
    for (double side : {-1e-5, 1e-5})
      EXPECT_NEAR(p.curve_rate(b[i] + side), end ? 1.0 : 0.6, 1e-7) << i;  // flat: no kink
    // Halfway: 1 + depth, in the first and last interval 1 - depth g(1/2), g(1/2) = -0.4375.
    if (i + 1 < b.size()) {
      EXPECT_NEAR(p.curve_rate((b[i] + b[i + 1]) / 2), i == 0 || i + 2 == b.size() ? 1.175 : 1.4, 1e-12) << i;
    }
    for (int c = 0; c < kNumCurves; c += 7) EXPECT_NEAR(pulsed.value(c, b[i]), plain.value(c, b[i]), 1e-12);
  }
  // Outside the pulse beats (after the last): the clock is t.
  const double after = (b.back() + raw.beat_times_s.back()) / 2;
  EXPECT_EQ(p.curve_time_s(after), after);
  EXPECT_EQ(p.curve_rate(after), 1.0);
  std::uniform_real_distribution<double> U(pulsed.start_s(), pulsed.end_s());
  double prev_w = -1;
  std::vector<double> ts;
  for (int i = 0; i < 300; ++i) ts.push_back(U(rng));
  std::sort(ts.begin(), ts.end());
  for (double t : ts) {
    const double w = p.curve_time_s(t);
    EXPECT_GT(w, prev_w);  // monotone: the dance never runs backwards
    prev_w = w;
    EXPECT_NEAR((p.curve_time_s(t + 1e-6) - p.curve_time_s(t - 1e-6)) / 2e-6, p.curve_rate(t), 1e-5);
    for (int c : {0, 1, rotation_curve(16, 2)}) {
      EXPECT_NEAR(pulsed.value(c, t), plain.value(c, w), 1e-12);
      if (std::abs(t - w) > 1e-4) {
        EXPECT_NE(pulsed.value(c, t), plain.value(c, t));
      }
      EXPECT_NEAR(pulsed.derivative(c, t), plain.derivative(c, w) * p.curve_rate(t), 1e-9);
    }
  }
  // The keyframes: a key every 1/60 s, the curves reproduced by the glTF formula.
  const df::motion::Keyframes kf = pulsed.to_keyframes();
  EXPECT_EQ(kf.validation_error(), "");
  // A key every 1/60 s and at the 1 + 3 x 2 knots of each segment (some merged with the grid).
  EXPECT_GE(kf.root_translation_m.num_keys(), (pulsed.end_s() - pulsed.start_s()) * 60);
  EXPECT_LE(kf.root_translation_m.num_keys(), (pulsed.end_s() - pulsed.start_s()) * 60 + 2 + 7 * raw.num_segments());
  double worst = 0;
  for (double t : ts) {
    const Vec3 r{gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.x; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.y; }),
                 gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.z; })};
    worst = std::max(worst, df::motion::norm(r - pulsed.pose_at(t).root_translation_m));
    const auto& tr = kf.rotations[9];
    const Quat q = df::motion::normalized(Quat{gltf_cubic(tr, t, [](const Quat& v) { return v.x; }),
                                                gltf_cubic(tr, t, [](const Quat& v) { return v.y; }),
                                                gltf_cubic(tr, t, [](const Quat& v) { return v.z; }),
                                                gltf_cubic(tr, t, [](const Quat& v) { return v.w; })});
    const Quat o = pulsed.pose_at(t).local_rotations[9];
    worst = std::max({worst, std::abs(q.x - o.x), std::abs(q.y - o.y), std::abs(q.z - o.z), std::abs(q.w - o.w)});
  }
  // Pulse beats 0.15-0.4 s apart here, about 0.2 mm / 2e-4 at most (docs/CURVES.md "Beat pulse").
  EXPECT_LT(worst, 3e-4);
  // Bad pulses.
  const double nan = std::nan("");
  const std::vector<std::pair<std::string, std::function<void(RawCurves&)>>> cases = {
      {"pulse depth -0.1 is outside", [](RawCurves& r) { r.pulse.depth = -0.1; }},
      {"pulse depth 0.95 is outside", [](RawCurves& r) { r.pulse.depth = 0.95; }},
      {"pulse depth nan", [&](RawCurves& r) { r.pulse.depth = nan; }},
      {"pulse beat 3 time", [](RawCurves& r) { r.pulse.beat_times_s[3] = r.pulse.beat_times_s[2]; }},
      {"pulse beat 0 time -1", [](RawCurves& r) { r.pulse.beat_times_s[0] = -1; }},
      {"needs at least 3 pulse beats, has 2", [](RawCurves& r) { r.pulse.beat_times_s.resize(2); }},
      {"reach outside the key poses'", [](RawCurves& r) { r.pulse.beat_times_s.front() -= 0.05; }},
      {"reach outside the key poses'", [](RawCurves& r) { r.pulse.beat_times_s.push_back(r.beat_times_s.back() + 0.1); }},
  };
  for (const auto& [expect, mutate] : cases) {
    RawCurves r = raw;
    mutate(r);
    EXPECT_NE(r.validation_error().find(expect), std::string::npos) << expect << " in " << r.validation_error();
  }
  RawCurves none = raw;
  none.pulse.beat_times_s.clear();
  none.pulse.depth = 0;
  EXPECT_EQ(none.validation_error(), "");
}

// The pulse's extremes: exactly 3 pulse beats (an ease-in and an ease-out interval only), the
// largest depth (the clock still runs forward, at 0.1 on the beat), the keys at double
// precision, and a key span that the pulse covers only in part.
TEST(tcb_test, a_beat_pulse_at_its_extremes_keeps_time_and_runs_forward) {
  for (const double depth : {0.9, 0.3}) {
    BeatPulse p;
    p.beat_times_s = {1.0, 1.5, 2.25};
    p.depth = depth;
    ASSERT_TRUE(p.active());
    EXPECT_NEAR(p.curve_time_s(1.5), 1.5, 1e-12);
    EXPECT_NEAR(p.curve_rate(1.5), 1 - depth, 1e-12);
    for (double b : {1.0, 2.25}) EXPECT_NEAR(p.curve_rate(b), 1.0, 1e-12);
    double prev = 0.9, min_rate = 2, integral = 0;
    const int n = 20000;
    for (int i = 0; i <= n; ++i) {
      const double t = 0.9 + 1.5 * i / n, w = p.curve_time_s(t);
      EXPECT_GE(w, prev);
      prev = w;
      min_rate = std::min(min_rate, p.curve_rate(t));
      if (t > 1.0 && t <= 1.5) integral += p.curve_rate(t) * 1.5 / n;
    }
    EXPECT_NEAR(min_rate, 1 - depth, 1e-6);
    EXPECT_NEAR(integral, 0.5, 1e-3);  // the interval's duration kept
    // Its derivative is continuous at the middle beat (both intervals flat there).
    EXPECT_NEAR(p.curve_rate(1.5 - 1e-4), p.curve_rate(1.5 + 1e-4), 1e-5);
  }
  // Pulse beats over part of the keys' span: the curves outside it are the unpulsed ones, and
  // the keyframes (double-precision times) reproduce the played curves.
  std::mt19937 rng(5);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 6;
  RawCurves raw = df::test::random_curves(rng, spec);
  const Curves plain(raw);
  raw.pulse.depth = 0.9;
  for (int k = 1; k + 1 < raw.num_keys(); ++k) raw.pulse.beat_times_s.push_back(raw.beat_times_s[k]);
  ASSERT_EQ(raw.validation_error(), "");
  const Curves pulsed(raw);
  const double before = (raw.beat_times_s[0] + raw.beat_times_s[1]) / 2;
  EXPECT_EQ(pulsed.value(7, before), plain.value(7, before));
  const df::motion::Keyframes kf = pulsed.to_keyframes(false);
  ASSERT_EQ(kf.validation_error(), "");
  EXPECT_EQ(kf.root_translation_m.times_s.front(), raw.beat_times_s.front());
  EXPECT_EQ(kf.root_translation_m.times_s.back(), raw.beat_times_s.back());
  double worst = 0;
  for (double t = pulsed.start_s(); t < pulsed.end_s(); t += 0.0123)
    worst = std::max(worst, std::abs(gltf_cubic(kf.root_translation_m, t, [](const Vec3& v) { return v.y; }) -
                                     pulsed.pose_at(t).root_translation_m.y));
  EXPECT_LT(worst, 3e-4);
}

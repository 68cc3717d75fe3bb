// Time alignment: kinematic beats, BC, and the scale / offset estimate on synthetic motion whose
// true drift is known.
#include "data/alignment.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"

using namespace df;
using namespace df::motion;

namespace {

// Every joint moves with speed |sin(pi f t)|-like pulses: speed minima exactly at times k / f.
std::vector<PerJoint<Vec3>> pulsing_motion(double fps, double seconds, double beat_hz, double phase_s) {
  std::vector<PerJoint<Vec3>> out;
  const int n = static_cast<int>(seconds * fps);
  for (int k = 0; k < n; ++k) {
    const double t = k / fps;
    // Position x(t) = t - sin(2 pi f (t - phase)) / (2 pi f): speed 1 - cos(...) = 0 at beats.
    const double w = 2 * M_PI * beat_hz;
    const double x = t - std::sin(w * (t - phase_s)) / w;
    PerJoint<Vec3> p{};
    for (int j = 0; j < kNumJoints; ++j) p[j] = Vec3{x, 0.01 * j, 0};
    out.push_back(p);
  }
  return out;
}

std::vector<double> grid(double start, double period, int n) {
  std::vector<double> b;
  for (int i = 0; i < n; ++i) b.push_back(start + i * period);
  return b;
}

}  // namespace

TEST(alignment_test, beat_consistency_matches_the_formula) {
  // Music beats 1, 2, 3; kinematic beats 1.0 (exact), 2.1 (0.1 off), none near 3 (nearest 2.1).
  const std::vector<double> music{1, 2, 3}, kin{1.0, 2.1};
  const double s = 0.05;
  const double expect = (1 + std::exp(-0.01 / (2 * s * s)) + std::exp(-0.81 / (2 * s * s))) / 3;
  EXPECT_NEAR(data::beat_consistency(music, kin, s), expect, 1e-12);
  EXPECT_DOUBLE_EQ(data::beat_consistency(music, {}, s), 0.0);
  // A window keeps only the music beats inside it.
  EXPECT_NEAR(data::beat_consistency(music, kin, s, 0.5, 1.5), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(data::beat_consistency(music, kin, s, 10, 11), 0.0);
}

TEST(alignment_test, kinematic_beats_are_the_speed_minima) {
  const double fps = 50, hz = 2.0, phase = 0.13;
  const auto kin = data::kinematic_beats(pulsing_motion(fps, 10, hz, phase), fps);
  ASSERT_GE(kin.size(), 18u);
  for (double t : kin) {
    const double k = std::round((t - phase) * hz);
    // Within half a frame inside; the smoothing's reflection may shift the ends by a frame.
    const double tol = (t > 0.5 && t < 9.5) ? 0.5 / fps + 1e-9 : 1.5 / fps;
    EXPECT_NEAR(t, phase + k / hz, tol) << t;
  }
  EXPECT_TRUE(data::kinematic_beats(pulsing_motion(fps, 0.03, hz, 0), fps).empty());
  EXPECT_THROW(data::kinematic_beats({}, 0), Error);
}

TEST(alignment_test, estimate_recovers_a_known_drift_and_offset) {
  // The music beats every 0.5 s from song time 3.0; the motion was "recorded" 1.2 % fast and
  // starts 0.12 s after its nominal start: its own beats come every 0.5 / 1.012 s, phase 0.
  const double fps = 25, true_scale = 1.012, true_offset = 0.12, nominal = 2.88;
  const double period_music = 0.5;
  const auto motion = pulsing_motion(fps, 40, true_scale / period_music, 0.0);
  const auto music = grid(nominal + true_offset, period_music, 90);
  const auto v = data::kinetic_velocity(motion, fps);
  const data::Alignment al = data::estimate_alignment(music, v, fps, nominal);
  EXPECT_NEAR(al.scale, true_scale, 0.001);
  EXPECT_NEAR(al.offset_s, true_offset, 0.03);
  EXPECT_GT(al.bc_after, 0.9);
  EXPECT_LT(al.bc_before, al.bc_after);
  EXPECT_GT(al.energy_after, al.energy_before);
  EXPECT_NEAR(al.song_time(nominal, 10.0), nominal + al.offset_s + al.scale * 10.0, 1e-12);
}

TEST(alignment_test, estimate_keeps_an_aligned_motion_in_place) {
  const double fps = 30, nominal = 1.0;
  const auto motion = pulsing_motion(fps, 30, 1.0 / 0.6, 0.0);
  const auto music = grid(nominal, 0.6, 60);
  const auto al = data::estimate_alignment(music, data::kinetic_velocity(motion, fps), fps, nominal);
  EXPECT_NEAR(al.scale, 1.0, 0.001);
  EXPECT_NEAR(al.offset_s, 0.0, 0.03);
  EXPECT_GT(al.bc_before, 0.8);  // the beats at the motion's very ends have no minimum
  EXPECT_NEAR(al.bc_after, al.bc_before, 0.05);
}

TEST(alignment_test, bad_grid_is_a_usage_error) {
  data::AlignmentOptions o;
  o.scale_step = 0;
  try {
    data::estimate_alignment({1, 2}, {1, 2, 1}, 25, 0, o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage);
  }
}

// The dance-quality and physical measures on clips whose values are worked out
// by hand. Their agreement with the reference ../shared/tools/dance_check.py on a generated
// .glb is checked in tests/cli/evaluate_cli_test.cpp (dance_measures_agree_with_dance_check).
#include "eval/dance_measures.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

#include "eval/motion_metrics.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace df::eval {
namespace {

using motion::MotionClip;
using motion::Pose;
using motion::Vec3;
constexpr double kPi = std::numbers::pi;
constexpr int kLElbow = 18, kLWrist = 20, kLHand = 22;

// A clip of `seconds` at `fps` whose pose at time t is pose(t).
MotionClip clip_of(double fps, double seconds, const std::function<Pose(double)>& pose) {
  MotionClip c;
  c.fps = fps;
  const int frames = static_cast<int>(std::lround(seconds * fps)) + 1;
  for (int k = 0; k < frames; ++k) c.frames.push_back(pose(k / fps));
  return c;
}

ClipJoints joints_of(const MotionClip& c) { return clip_joints(c, c.fps, "test"); }

// The rest pose standing: the root at `height` above the rest pose's lowest foot point on y = 0.
double standing_root_height() {
  const auto rest = motion::smpl_skeleton().rest_positions_m();
  double low = 1e9;
  for (int j : {7, 8, 10, 11}) low = std::min(low, rest[j].y);
  return -low;
}

// The left elbow turning about z at omega rad/s (the heading and pelvis fixed).
MotionClip elbow_spin(double omega, double seconds, double yaw = 0) {
  const double h = standing_root_height();
  return clip_of(60, seconds, [&](double t) {
    Pose p;
    p.root_translation_m = {0, h, 0};
    p.local_rotations[0] = motion::from_axis_angle(Vec3{0, 1, 0}, yaw);
    p.local_rotations[kLElbow] = motion::from_axis_angle(Vec3{0, 0, 1}, omega * t);
    return p;
  });
}

// Distances from the elbow's z axis of the two joints the elbow carries (wrist, hand).
std::pair<double, double> elbow_radii() {
  const auto& off = motion::smpl_skeleton().rest_offsets_m;
  const Vec3 w = off[kLWrist], hand = off[kLWrist] + off[kLHand];
  return {std::hypot(w.x, w.y), std::hypot(hand.x, hand.y)};
}

std::vector<double> grid(double first, double step, double last) {
  std::vector<double> v;
  for (double t = first; t <= last + 1e-9; t += step) v.push_back(t);
  return v;
}

TEST(dance_measures_test, limb_speed_of_a_joint_turning_at_a_known_rate) {
  const double omega = 2.0;
  const auto [rw, rh] = elbow_radii();
  // Central differences of a circle: chord speed 2 r sin(omega / fps) * fps / 2.
  const double chord = std::sin(omega / 60) * 60 / omega;
  const double expected = omega * (rw + rh) * chord / 24;
  EXPECT_NEAR(limb_speed_m_per_s(joints_of(elbow_spin(omega, 4))), expected, 1e-9);
  // The heading is removed: the same motion facing another way has the same limb speed.
  EXPECT_NEAR(limb_speed_m_per_s(joints_of(elbow_spin(omega, 4, 1.3))), expected, 1e-9);
}

TEST(dance_measures_test, turning_in_place_has_no_limb_speed) {
  const double h = standing_root_height();
  const ClipJoints j = joints_of(clip_of(60, 3, [&](double t) {
    Pose p;
    p.root_translation_m = {0.3 * t, h, 0};  // walks and spins: no pelvis-relative motion
    p.local_rotations[0] = motion::from_axis_angle(Vec3{0, 1, 0}, 3.0 * t);
    return p;
  }));
  EXPECT_NEAR(limb_speed_m_per_s(j), 0.0, 1e-9);
  EXPECT_GT(mean_joint_speed(j)[10], 0.5);  // the world joints do move
  // heading_free_positions: the hip line along +x (so forward is +z), and every frame the same
  // pose about the pelvis.
  const auto q = heading_free_positions(j);
  for (const auto& f : q) {
    EXPECT_GT(f[1].x - f[2].x, 0.05);
    EXPECT_NEAR(f[1].z, f[2].z, 1e-12);
    for (int k = 0; k < 24; ++k) EXPECT_TRUE(test::near(f[k], q[0][k], 1e-9)) << k;
  }
}

TEST(dance_measures_test, beat_displacement_and_path_ratio_of_a_turning_joint) {
  const double omega = 2.0;  // rad/s; beats every 0.5 s = 30 frames: 1 rad between beats
  const auto [rw, rh] = elbow_radii();
  const ClipJoints j = joints_of(elbow_spin(omega, 6));
  const std::vector<double> beats = grid(0.5, 0.5, 5.5);
  const double theta = omega * 0.5;
  EXPECT_NEAR(beat_displacement_m(j, beats), 2 * std::sin(theta / 2) * (rw + rh) / 24, 1e-9);
  // The wrist and hand move on circles: 30 chords of theta / 30 over one chord of theta; the
  // joints that do not move (straight line 0) are skipped.
  EXPECT_NEAR(beat_path_ratio(j, beats), 30 * std::sin(theta / 60) / std::sin(theta / 2), 1e-9);
  // A straight-line motion has ratio 1.
  const double h = standing_root_height();
  const ClipJoints line = joints_of(clip_of(60, 6, [&](double t) {
    Pose p;
    p.root_translation_m = {0, h + 0.2 * t, 0};
    return p;
  }));
  EXPECT_TRUE(std::isnan(beat_path_ratio(line, beats)));  // pelvis-relative: nothing moves
  EXPECT_NEAR(beat_displacement_m(line, beats), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(beat_displacement_m(j, {1.0})));
}

TEST(dance_measures_test, beat_frames_are_the_beats_strictly_inside_the_clip) {
  const ClipJoints j = joints_of(elbow_spin(1, 1));  // 61 frames, 0 .. 1 s
  EXPECT_EQ(beat_frames(j, {0.0, 0.25, 0.5, 0.999, 1.0, 2.0}), (std::vector<int>{15, 30, 60}));
}

TEST(dance_measures_test, jerk25_of_a_cubic_motion) {
  // x = a t^3: the third difference is exactly 6 a dt^3 for every joint.
  const double a = 0.4, h = standing_root_height();
  auto pose = [&](double t) {
    Pose p;
    p.root_translation_m = {a * t * t * t, h, 0};
    return p;
  };
  const ClipJoints j25 = joints_of(clip_of(25, 3, pose));
  const ClipJoints j60 = joints_of(clip_of(60, 3, pose));
  const DanceMeasures m = dance_measures(j60, &j25, {});
  EXPECT_NEAR(m.jerk25_m_per_s3, 6 * a, 1e-6);
  EXPECT_TRUE(std::isnan(dance_measures(j60, nullptr, {}).jerk25_m_per_s3));
  // Without beats the beat measures are undefined, the others are not.
  EXPECT_TRUE(std::isnan(m.bc01));
  EXPECT_TRUE(std::isnan(m.period_per_beat));
  EXPECT_FALSE(std::isnan(m.limb_m_per_s));
  EXPECT_FALSE(std::isnan(m.minima_per_s));
}

TEST(dance_measures_test, below_the_floor_half_the_time_and_in_the_air) {
  const double h = standing_root_height();
  // 3 cm below the floor for the first half of the frames, standing for the rest.
  const MotionClip c = clip_of(60, 2, [&](double t) {
    Pose p;
    p.root_translation_m = {0, h - (t < 1.0 - 1e-9 ? 0.03 : 0.0), 0};
    return p;
  });
  const ClipJoints j = joints_of(c);
  ASSERT_EQ(j.num_frames() % 2, 1);
  const FootMeasures f = foot_measures(j);
  EXPECT_NEAR(f.below_frac, 60.0 / 121.0, 1e-12);
  EXPECT_EQ(f.air_frac, 0.0);
  EXPECT_NEAR(f.slide_m_per_s, 0.0, 1e-12);  // in contact, not moving
  // 20 cm up: both feet in the air, no contact.
  const ClipJoints up = joints_of(clip_of(60, 2, [&](double) {
    Pose p;
    p.root_translation_m = {0, h + 0.2, 0};
    return p;
  }));
  const FootMeasures u = foot_measures(up);
  EXPECT_EQ(u.air_frac, 1.0);
  EXPECT_EQ(u.below_frac, 0.0);
  EXPECT_TRUE(std::isnan(u.slide_m_per_s));
}

TEST(dance_measures_test, sliding_feet_and_the_hip_speed) {
  const double h = standing_root_height();
  // Standing on the floor and gliding at 2 m/s: the feet slide at 2 m/s, the pelvis moves at 2.
  const ClipJoints j = joints_of(clip_of(60, 2, [&](double t) {
    Pose p;
    p.root_translation_m = {2.0 * t, h + 0.01, 0};
    return p;
  }));
  EXPECT_NEAR(foot_measures(j).slide_m_per_s, 2.0, 1e-9);
  EXPECT_NEAR(hip_max_speed_m_per_s(j), 2.0, 1e-9);
  // The largest, not the mean: 1 m/s, then 3 m/s for the last half second.
  const ClipJoints k = joints_of(clip_of(60, 2, [&](double t) {
    Pose p;
    p.root_translation_m = {t < 1.5 ? t : 1.5 + 3 * (t - 1.5), h, 0};
    return p;
  }));
  EXPECT_NEAR(hip_max_speed_m_per_s(k), 3.0, 1e-9);
}

TEST(dance_measures_test, knee_bent_backwards) {
  auto knees = [](double left_deg, double right_deg) {
    return joints_of(clip_of(60, 1, [&](double) {
      Pose p;
      p.root_translation_m = {0, 1, 0};
      p.local_rotations[4] = motion::from_axis_angle(Vec3{1, 0, 0}, left_deg * kPi / 180);
      p.local_rotations[5] = motion::from_axis_angle(Vec3{1, 0, 0}, right_deg * kPi / 180);
      return p;
    }));
  };
  EXPECT_EQ(knee_hyperextension_frac(knees(-20, 0)), 1.0);
  EXPECT_EQ(knee_hyperextension_frac(knees(0, -20)), 1.0);
  EXPECT_EQ(knee_hyperextension_frac(knees(-5, 60)), 0.0);   // within 10 degrees; bent forward
  EXPECT_EQ(knee_hyperextension_frac(knees(90, 170)), 0.0);  // large forward bends
  // Bent backwards for the second half only.
  const ClipJoints half = joints_of(clip_of(60, 2, [&](double t) {
    Pose p;
    p.root_translation_m = {0, 1, 0};
    p.local_rotations[4] = motion::from_axis_angle(Vec3{1, 0, 0}, (t < 1 - 1e-9 ? 30 : -30) * kPi / 180);
    return p;
  }));
  EXPECT_NEAR(knee_hyperextension_frac(half), 61.0 / 121.0, 1e-12);
}

// The root glides with speed 1 - cos(2 pi t / period) m/s: the mean joint speed has that
// period, with minima (stops) at t = k period.
MotionClip stopping_glide(double period_s, double seconds) {
  const double h = standing_root_height();
  return clip_of(60, seconds, [=](double t) {
    Pose p;
    p.root_translation_m = {t - std::sin(2 * kPi * t / period_s) * period_s / (2 * kPi), h, 0};
    return p;
  });
}

TEST(dance_measures_test, period_of_two_beats) {
  const ClipJoints j = joints_of(stopping_glide(1.0, 10));
  EXPECT_NEAR(dominant_speed_period_s(j), 1.0, 1.0 / 60 + 1e-9);
  const std::vector<double> beats = grid(0.0, 0.5, 10.0);  // period = 2 beats
  const DanceMeasures m = dance_measures(j, nullptr, beats);
  EXPECT_NEAR(m.period_per_beat, 2.0, 0.1);
  // Minima at 1, 2, ..., 9 s: 9 over 10 s.
  EXPECT_NEAR(m.minima_per_s, 0.9, 1e-12);
  const auto minima = smoothed_speed_minima_s(j);
  ASSERT_EQ(minima.size(), 9u);
  for (size_t i = 0; i < minima.size(); ++i) EXPECT_NEAR(minima[i], i + 1.0, 1.0 / 60 + 1e-9);
  // Beats in (0.5, 9.5): 1.0, 1.5, ..., 9.0; those on whole seconds hit a minimum, those half way
  // are 0.5 s from one (exp(-12.5) each).
  const double half = std::exp(-0.25 / (2 * 0.01));
  EXPECT_NEAR(m.bc01, (9 + 8 * half) / 17, 1e-9);
  EXPECT_GE(m.bc01_chance, 0.0);
  EXPECT_LE(m.bc01_chance, 1.0);
  // The chance level: the mean BC over 30 random phases of the beats, below the aligned BC.
  EXPECT_LT(m.bc01_chance, m.bc01);
  // Period 3 beats with beats every 0.5 s: a 1.5 s speed period.
  const ClipJoints k = joints_of(stopping_glide(1.5, 12));
  EXPECT_NEAR(dance_measures(k, nullptr, grid(0.0, 0.5, 12.0)).period_per_beat, 3.0, 0.1);
}

TEST(dance_measures_test, a_still_clip_has_no_period_and_no_minima) {
  const double h = standing_root_height();
  const ClipJoints j = joints_of(clip_of(60, 4, [&](double) {
    Pose p;
    p.root_translation_m = {0, h, 0};
    return p;
  }));
  EXPECT_TRUE(std::isnan(dominant_speed_period_s(j)));
  const BeatAlignment ba = beat_alignment(j, grid(0, 0.5, 4));
  EXPECT_EQ(ba.minima_per_s, 0.0);
  EXPECT_TRUE(std::isnan(ba.bc01));  // no minima
  EXPECT_TRUE(std::isnan(ba.bc01_chance));
  EXPECT_EQ(limb_speed_m_per_s(j), 0.0);
  EXPECT_EQ(hip_max_speed_m_per_s(j), 0.0);
}

TEST(dance_measures_test, median_beat_interval) {
  EXPECT_DOUBLE_EQ(median_beat_interval_s({0, 0.5, 1.5, 2.0}), 0.5);
  EXPECT_DOUBLE_EQ(median_beat_interval_s({0, 0.5, 1.5, 2.0, 4.0}), 0.75);
  EXPECT_TRUE(std::isnan(median_beat_interval_s({1.0})));
}

TEST(dance_measures_test, rows_carry_the_measures_and_the_json_and_table_show_them) {
  std::vector<EvalClip> set;
  for (int i = 0; i < 2; ++i) {
    EvalClip c;
    c.name = std::string("c") + std::to_string(i);
    c.motion = stopping_glide(1.0, 6 + i);
    c.music_beats_s = grid(0.0, 0.5, 6.0);
    set.push_back(c);
  }
  const MetricsRow gt = compute_ground_truth_row(set);
  const ClipJoints j0 = joints_of(set[0].motion), j1 = joints_of(set[1].motion);
  const double hip = 0.5 * (hip_max_speed_m_per_s(j0) + hip_max_speed_m_per_s(j1));
  EXPECT_NEAR(gt.dance.hip_max_m_per_s, hip, 1e-12);
  EXPECT_NEAR(gt.dance.period_per_beat, 2.0, 0.1);
  EXPECT_NEAR(gt.dance.jerk25_m_per_s3,
              0.5 * (mean_jerk(clip_joints(set[0].motion, 25, "a")) +
                     mean_jerk(clip_joints(set[1].motion, 25, "b"))),
              1e-9);
  // At another evaluation fps the measures stay at 60 fps.
  MetricsOptions o30;
  o30.fps = 30;
  const MetricsRow at30 = compute_metrics_row("m", set, set, o30);
  EXPECT_NEAR(at30.dance.hip_max_m_per_s, hip, 1e-12);
  EXPECT_NEAR(at30.dance.bc01, gt.dance.bc01, 1e-12);

  test::TempDir dir;
  MetricsReport rep{{}, {gt, compute_metrics_row("m", set, set)}};
  rep.rows[1].dance.slide_m_per_s = std::numeric_limits<double>::quiet_NaN();
  write_metrics_json(dir / "m.json", rep);
  const MetricsReport back = read_metrics_json(dir / "m.json");
  ASSERT_EQ(back.rows.size(), 2u);
  for (const auto& f : dance_measure_fields()) {
    const double a = rep.rows[0].dance.*(f.member), b = back.rows[0].dance.*(f.member);
    if (std::isnan(a)) {
      EXPECT_TRUE(std::isnan(b)) << f.key;
    } else {
      EXPECT_DOUBLE_EQ(a, b) << f.key;
    }
  }
  EXPECT_TRUE(std::isnan(back.rows[1].dance.slide_m_per_s));
  const std::string json = test::read_text(dir / "m.json");
  for (const auto& f : dance_measure_fields())
    EXPECT_NE(json.find(std::string("\"") + f.key + "\""), std::string::npos) << f.key;
  const std::string table = format_metrics_table(back);
  EXPECT_NE(table.find("dance quality and physical measures"), std::string::npos) << table;
  EXPECT_NE(table.find("period/beat"), std::string::npos) << table;
  EXPECT_NE(table.find("knee_hyper"), std::string::npos) << table;
  EXPECT_NE(table.find("PVar+"), std::string::npos) << table;
  // A file written before the measures existed reads them as NaN.
  test::write_text(dir / "old.json",
                   R"({"fps": 60, "rows": [{"name": "x", "npss": 1, "pfd": 1, "vfd": 1, "pvar": 1,
                   "bc": 1, "fid_k": 1, "fid_g": 1, "div_k": 1, "div_g": 1, "bas": 1,
                   "foot_skating": 1, "jerk": 1}]})");
  const MetricsReport old = read_metrics_json(dir / "old.json");
  EXPECT_TRUE(std::isnan(old.rows[0].dance.limb_m_per_s));
  EXPECT_EQ(old.rows[0].jerk, 1.0);
}

}  // namespace
}  // namespace df::eval

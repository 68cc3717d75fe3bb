// The cleanup stage (docs/CLEANUP.md): two-bone IK, knee limits, grounding, foot locking,
// smoothness (jerk), degenerate and impossible input.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/error.h"
#include "cleanup/cleanup.h"
#include "cleanup/ik.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace {

using df::cleanup::CleanupOptions;
using df::cleanup::kLeftLeg;
using df::cleanup::kRightLeg;
using df::motion::MotionClip;
using df::motion::Pose;
using df::motion::Quat;
using df::motion::Vec3;

constexpr double kDeg = M_PI / 180;
const auto& sk() { return df::motion::smpl_skeleton(); }

Quat axis_angle(double x, double y, double z, double deg) { return df::motion::from_axis_angle(Vec3{x, y, z}, deg * kDeg); }

Pose random_pose(std::mt19937& rng, double spread_deg) {
  std::normal_distribution<double> n(0, 1);
  Pose p;
  p.root_translation_m = {n(rng) * 0.3, 0.9 + n(rng) * 0.05, n(rng) * 0.3};
  for (int j = 0; j < df::motion::kNumJoints; ++j)
    p.local_rotations[j] = df::motion::from_axis_angle(Vec3{n(rng), n(rng), n(rng)} * (spread_deg * kDeg / 1.7));
  // Knees bend forwards only (a hinge with a little swing).
  for (int k : {4, 5}) {
    std::uniform_real_distribution<double> u(5, 120);
    p.local_rotations[k] = axis_angle(1, 0, 0, u(rng)) * axis_angle(0, 0, 1, n(rng) * 3);
  }
  return p;
}

double bone(const df::motion::PerJoint<Vec3>& p, int a, int b) { return df::motion::norm(p[a] - p[b]); }

TEST(LegIk, ReachesReachableTargetsWithin1mmAndKeepsBoneLengths) {
  std::mt19937 rng(5);
  df::cleanup::LegIkOptions o;
  o.max_extension = 1.0;  // every target below is within the leg's full reach
  int solved = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Pose pose = random_pose(rng, 25);
    // A reachable target: the ankle of the same pose with another hip and knee rotation.
    Pose other = pose;
    other.local_rotations[kLeftLeg.hip] = random_pose(rng, 35).local_rotations[kLeftLeg.hip];
    other.local_rotations[kLeftLeg.knee] = random_pose(rng, 0).local_rotations[kLeftLeg.knee];
    const Vec3 target = df::motion::forward_kinematics(sk(), other).positions_m[kLeftLeg.ankle];
    const auto before = df::motion::forward_kinematics(sk(), pose).positions_m;
    const Quat foot_rot = axis_angle(0, 1, 0, 30);
    const auto r = df::cleanup::solve_leg(pose, kLeftLeg, target, &foot_rot, o);
    const auto after = df::motion::forward_kinematics(sk(), pose);
    EXPECT_LT(df::motion::norm(after.positions_m[kLeftLeg.ankle] - target), 1e-3) << trial;
    EXPECT_LT(r.residual_m, 1e-3);
    EXPECT_NEAR(bone(after.positions_m, kLeftLeg.hip, kLeftLeg.knee), bone(before, kLeftLeg.hip, kLeftLeg.knee), 1e-9);
    EXPECT_NEAR(bone(after.positions_m, kLeftLeg.knee, kLeftLeg.ankle), bone(before, kLeftLeg.knee, kLeftLeg.ankle), 1e-9);
    EXPECT_TRUE(df::test::same_rotation(after.rotations[kLeftLeg.ankle], foot_rot, 1e-9));
    // The hip and every other joint stay; the knee stays within its hinge limits.
    EXPECT_TRUE(df::test::near(after.positions_m[kLeftLeg.hip], before[kLeftLeg.hip], 1e-12));
    EXPECT_TRUE(df::test::near(after.positions_m[kRightLeg.ankle], before[kRightLeg.ankle], 1e-12));
    const double flex = df::cleanup::knee_angles(pose.local_rotations[kLeftLeg.knee]).flexion_rad;
    EXPECT_GE(flex, o.min_flexion_rad - 1e-9);
    EXPECT_LE(flex, o.max_flexion_rad + 1e-9);
    solved += r.reached;
  }
  EXPECT_EQ(solved, 300);
}

TEST(LegIk, KeepsTheKneesBendPlane) {
  Pose pose;
  pose.root_translation_m = {0, 0.9, 0};
  pose.local_rotations[kLeftLeg.knee] = axis_angle(1, 0, 0, 40);
  const auto before = df::motion::forward_kinematics(sk(), pose);
  const Vec3 target = before.positions_m[kLeftLeg.ankle] + Vec3{0, 0.08, 0.0};  // lift the foot 8 cm
  df::cleanup::solve_leg(pose, kLeftLeg, target, nullptr, {});
  const auto after = df::motion::forward_kinematics(sk(), pose);
  // The knee's hinge axis (its local x in the world) barely turns; the knee bends more.
  const Vec3 ax0 = df::motion::rotate(before.rotations[kLeftLeg.knee], {1, 0, 0});
  const Vec3 ax1 = df::motion::rotate(after.rotations[kLeftLeg.knee], {1, 0, 0});
  EXPECT_GT(df::motion::dot(ax0, ax1), std::cos(2 * kDeg));
  EXPECT_GT(df::cleanup::knee_angles(pose.local_rotations[kLeftLeg.knee]).flexion_rad, 40 * kDeg);
}

TEST(LegIk, NoNanOnDegenerateInput) {
  df::cleanup::LegIkOptions o;
  for (double knee_deg : {0.0, -5.0, 150.0}) {
    Pose pose;
    pose.local_rotations[kLeftLeg.knee] = axis_angle(1, 0, 0, knee_deg);
    const auto p = df::motion::forward_kinematics(sk(), pose).positions_m;
    for (const Vec3& target : {p[kLeftLeg.hip], p[kLeftLeg.hip] + Vec3{0, -5, 0}, p[kLeftLeg.ankle],
                               p[kLeftLeg.hip] + Vec3{0, 1e-12, 0}, p[kLeftLeg.hip] + Vec3{0, 0.3, 0}}) {
      Pose q = pose;
      const auto r = df::cleanup::solve_leg(q, kLeftLeg, target, nullptr, o);
      EXPECT_TRUE(std::isfinite(r.residual_m));
      for (const auto& rot : q.local_rotations) {
        EXPECT_TRUE(df::motion::is_finite(rot));
        EXPECT_NEAR(df::motion::norm(rot), 1, 1e-9);
      }
    }
  }
}

TEST(KneeLimits, ClampFlexionAndSwing) {
  const double lo = -5 * kDeg, hi = 150 * kDeg, sw = 25 * kDeg;
  struct Case {
    Quat q;
    double want_flex_deg;
  };
  for (const Case& c : {Case{axis_angle(1, 0, 0, -40), -5}, Case{axis_angle(1, 0, 0, -180), -5},
                        Case{axis_angle(1, 0, 0, 170), 150}, Case{axis_angle(1, 0, 0, 60), 60}}) {
    const auto k = df::cleanup::knee_angles(df::cleanup::limit_knee(c.q, lo, hi, sw));
    EXPECT_NEAR(k.flexion_rad / kDeg, c.want_flex_deg, 1e-6);
  }
  const Quat swung = axis_angle(1, 0, 0, 30) * axis_angle(0, 0, 1, 40);
  const auto k = df::cleanup::knee_angles(df::cleanup::limit_knee(swung, lo, hi, sw));
  EXPECT_NEAR(k.flexion_rad / kDeg, 30, 1e-6);
  EXPECT_NEAR(df::motion::angle_between(k.swing, Quat::identity()) / kDeg, 25, 1e-6);

  // In a clip the limit is soft (no kink) and ends within a degree of the limit.
  MotionClip c;
  c.fps = 60;
  for (int f = 0; f < 120; ++f) {
    Pose p;
    p.root_translation_m = {0, 0.9, 0};
    p.local_rotations[kLeftLeg.knee] = axis_angle(1, 0, 0, -60 + f);  // -60 .. 59 degrees
    p.local_rotations[kRightLeg.knee] = axis_angle(1, 0, 0, 120 + f);  // 120 .. 239 -> wraps past 180
    c.frames.push_back(p);
  }
  CleanupOptions o;
  o.ground = o.lock_feet = false;
  const auto r = df::cleanup::clean_motion(c, o);
  EXPECT_GT(r.report.knee_frames_limited, 50);
  for (const auto& f : r.clip.frames)
    for (int knee : {4, 5}) {
      const double flex = df::cleanup::knee_angles(f.local_rotations[knee]).flexion_rad / kDeg;
      EXPECT_GE(flex, -5 - 1e-6);
      EXPECT_LE(flex, 150 + 1e-6);
    }
  // Frames far from the limits are untouched.
  EXPECT_TRUE(df::test::same_rotation(r.clip.frames[90].local_rotations[4], c.frames[90].local_rotations[4], 1e-12));
  // The right knee's sweep past 180 degrees stays folded (no jump to the straight limit).
  for (int f = 1; f < c.num_frames(); ++f) {
    const auto flex = [&](int g) { return df::cleanup::knee_angles(r.clip.frames[g].local_rotations[5]).flexion_rad / kDeg; };
    EXPECT_LT(std::abs(flex(f) - flex(f - 1)), 2.0) << f;
  }

  // A knee at 180 degrees that jitters across the +-180 wrap (backwards in the first frame) is
  // limited to the same side, the first frame's, in every frame.
  MotionClip jitter = c;
  for (int f = 0; f < jitter.num_frames(); ++f)
    for (int knee : {4, 5}) jitter.frames[f].local_rotations[knee] = axis_angle(1, 0, 0, f % 2 ? 179.5 : -179.5);
  for (const auto& f : df::cleanup::clean_motion(jitter, o).clip.frames)
    for (int knee : {4, 5}) EXPECT_NEAR(df::cleanup::knee_angles(f.local_rotations[knee]).flexion_rad / kDeg, -5, 0.5);

  // A knee that keeps turning past the folded limit (100 -> 345 degrees) stays folded through
  // the wrap (250 degrees) and does not wind up: half a turn beyond the limit it takes the nearer
  // limit again (345 = -15: straight).
  MotionClip turning = c;
  for (int f = 0; f < turning.num_frames(); ++f)
    turning.frames[f].local_rotations[4] = axis_angle(1, 0, 0, std::min(345.0, 100.0 + 2.0 * f));
  const auto turned = df::cleanup::clean_motion(turning, o).clip;
  EXPECT_NEAR(df::cleanup::knee_angles(turned.frames[75].local_rotations[4]).flexion_rad / kDeg, 150, 0.5);
  EXPECT_NEAR(df::cleanup::knee_angles(turned.frames.back().local_rotations[4]).flexion_rad / kDeg, -5, 0.5);
}

// A walking-in-place-ish clip: knees and hips swing, the root bobs and drifts.
MotionClip dance_clip(double seconds, double drift_mps, double root_y) {
  MotionClip c;
  c.fps = 60;
  const int n = static_cast<int>(seconds * 60);
  for (int f = 0; f < n; ++f) {
    const double t = f / 60.0;
    Pose p;
    p.root_translation_m = {drift_mps * t, root_y + 0.03 * std::sin(2 * M_PI * 2 * t), 0};
    const double s = std::sin(2 * M_PI * t);
    p.local_rotations[kLeftLeg.hip] = axis_angle(1, 0, 0, -20 * std::max(0.0, s));
    p.local_rotations[kLeftLeg.knee] = axis_angle(1, 0, 0, 10 + 40 * std::max(0.0, s));
    p.local_rotations[kRightLeg.hip] = axis_angle(1, 0, 0, -20 * std::max(0.0, -s));
    p.local_rotations[kRightLeg.knee] = axis_angle(1, 0, 0, 10 + 40 * std::max(0.0, -s));
    p.local_rotations[16] = axis_angle(0, 0, 1, -60 + 20 * s);
    c.frames.push_back(p);
  }
  return c;
}

double lowest_foot(const df::motion::PerJoint<Vec3>& p) {
  return std::min(std::min(p[7].y, p[10].y), std::min(p[8].y, p[11].y));
}

TEST(Cleanup, ASlidingPlantedFootIsHeldWithin1cm) {
  // Both feet down, knees bent 30 degrees; the whole figure slides 15 cm/s for 2 s.
  MotionClip c;
  c.fps = 60;
  for (int f = 0; f < 120; ++f) {
    Pose p;
    for (const auto& leg : {kLeftLeg, kRightLeg}) {
      p.local_rotations[leg.hip] = axis_angle(1, 0, 0, -15);
      p.local_rotations[leg.knee] = axis_angle(1, 0, 0, 30);
      p.local_rotations[leg.ankle] = axis_angle(1, 0, 0, -15);
    }
    p.root_translation_m = {0.15 * f / 60.0, 0, 0.05 * std::sin(f / 20.0)};
    const auto q = df::motion::forward_kinematics(sk(), p).positions_m;
    p.root_translation_m.y = -lowest_foot(q) + 0.01;
    c.frames.push_back(p);
  }
  const auto r = df::cleanup::clean_motion(c);
  ASSERT_FALSE(r.report.contacts.empty());
  const auto joints = df::motion::joint_positions(sk(), r.clip);
  int held = 0;
  for (const auto& ct : r.report.contacts) {
    const auto& leg = ct.foot == 0 ? kLeftLeg : kRightLeg;
    EXPECT_GE(ct.last_frame - ct.first_frame, 15);
    // Held where the contact is not blending into a re-plant of the same foot (lock_blend_s).
    const int blend = static_cast<int>(std::lround(df::cleanup::CleanupOptions{}.lock_blend_s * c.fps));
    const int a = ct.first_frame + blend, b = ct.last_frame - blend, mid = (a + b) / 2;
    if (a > b) continue;  // a contact as short as its two blends (at the clip's end)
    ++held;
    const Vec3 a0 = joints[mid][leg.ankle], t0 = joints[mid][leg.foot];
    for (int f = a; f <= b; ++f) {
      EXPECT_LT(df::motion::norm(joints[f][leg.ankle] - a0), 0.01) << f;
      EXPECT_LT(df::motion::norm(joints[f][leg.foot] - t0), 0.01) << f;
    }
  }
  EXPECT_GE(held, 2);  // each foot at least once
  // The original slid 15 cm; the pelvis still travels (the legs absorb it), the feet are on the floor.
  EXPECT_GT(joints.back()[0].x - joints.front()[0].x, 0.05);
  for (const auto& p : joints) EXPECT_NEAR(lowest_foot(p), 0, 0.02);
}

TEST(Cleanup, NoFootBelowTheFloorAfterPushing20cmDown) {
  const MotionClip raw = dance_clip(6, 0.1, 0.0);
  MotionClip c = raw;
  const auto j0 = df::motion::joint_positions(sk(), raw);
  for (size_t f = 0; f < c.frames.size(); ++f) c.frames[f].root_translation_m.y += -lowest_foot(j0[f]) - 0.2;
  const auto r = df::cleanup::clean_motion(c);
  const auto j = df::motion::joint_positions(sk(), r.clip);
  int touching = 0;
  for (const auto& p : j) {
    EXPECT_GE(lowest_foot(p), -0.02);
    touching += lowest_foot(p) < 0.03;
  }
  EXPECT_GT(touching, static_cast<int>(0.9 * j.size()));  // and it stands on the floor, not above it
  for (const auto& f : r.clip.frames) {
    EXPECT_TRUE(df::motion::is_finite(f.root_translation_m));
    for (const auto& q : f.local_rotations) EXPECT_TRUE(df::motion::is_finite(q));
  }
}

TEST(Cleanup, AddsNoJerkSpikes) {
  // In place (the feet locked, no re-plant) and travelling 0.3 m/s (re-plants every ~0.8 s).
  for (double drift : {0.0, 0.3}) {
    MotionClip c = dance_clip(8, drift, 0.85);
    const auto before = df::cleanup::joint_jerk(c, 25), after = df::cleanup::joint_jerk(df::cleanup::clean_motion(c).clip, 25);
    std::printf("drift %.1f m/s: jerk25 before mean %.1f max %.1f, after mean %.1f max %.1f m/s^3\n", drift,
                before.mean, before.max, after.mean, after.max);
    EXPECT_LT(after.max, (drift == 0 ? 1.5 : 3.0) * before.max);
    EXPECT_LT(after.mean, 1.5 * before.mean);
  }
}

TEST(Cleanup, AnyNumberOfWorkersGivesTheSameClip) {
  // 30 s at 60 fps travelling: several contacts per foot, frames cut into up to 3 ranges.
  const MotionClip c = dance_clip(30, 0.3, 0.85);
  ASSERT_GE(c.num_frames(), 3 * 512);
  const auto one = df::cleanup::clean_motion(c, {}, 1);
  ASSERT_GE(one.report.contacts.size(), 4u);
  for (int workers : {2, 3}) {
    const auto many = df::cleanup::clean_motion(c, {}, workers);
    ASSERT_EQ(many.report.contacts.size(), one.report.contacts.size()) << workers;
    EXPECT_EQ(many.report.max_pelvis_shift_m, one.report.max_pelvis_shift_m) << workers;
    ASSERT_EQ(many.clip.num_frames(), one.clip.num_frames());
    for (int f = 0; f < one.clip.num_frames(); ++f) {
      const Pose &a = one.clip.frames[f], &b = many.clip.frames[f];
      ASSERT_EQ(a.root_translation_m.x, b.root_translation_m.x) << workers << " frame " << f;
      ASSERT_EQ(a.root_translation_m.y, b.root_translation_m.y) << workers << " frame " << f;
      ASSERT_EQ(a.root_translation_m.z, b.root_translation_m.z) << workers << " frame " << f;
      for (int j = 0; j < df::motion::kNumJoints; ++j) {
        const Quat &qa = a.local_rotations[j], &qb = b.local_rotations[j];
        ASSERT_TRUE(qa.w == qb.w && qa.x == qb.x && qa.y == qb.y && qa.z == qb.z)
            << workers << " frame " << f << " joint " << j;
      }
    }
  }
  EXPECT_THROW(df::cleanup::clean_motion(c, {}, -1), df::Error);
}

TEST(Cleanup, ImpossibleInputGivesACleanFiniteDance) {
  // Root 100 m below the floor on half the frames, knees bent backwards 180 degrees.
  MotionClip c = dance_clip(4, 0.0, 0.9);
  for (size_t f = 0; f < c.frames.size(); ++f) {
    if (f % 40 < 20) c.frames[f].root_translation_m.y -= 100;
    c.frames[f].local_rotations[4] = axis_angle(1, 0, 0, -180);
  }
  const auto r = df::cleanup::clean_motion(c);
  const auto j = df::motion::joint_positions(sk(), r.clip);
  for (size_t f = 0; f < j.size(); ++f) {
    EXPECT_GE(lowest_foot(j[f]), -0.02) << f;
    EXPECT_LT(lowest_foot(j[f]), 0.2) << f;
    EXPECT_GE(df::cleanup::knee_angles(r.clip.frames[f].local_rotations[4]).flexion_rad, -5 * kDeg - 1e-6);
  }
  // Degenerate clips: constant, two frames, one frame.
  MotionClip still;
  still.fps = 60;
  still.frames.assign(30, Pose{});
  const auto s = df::cleanup::clean_motion(still);
  for (const auto& f : s.clip.frames) EXPECT_TRUE(df::motion::is_finite(f.root_translation_m));
  still.frames.resize(1);
  EXPECT_EQ(df::cleanup::clean_motion(still).clip.num_frames(), 1);
}

TEST(Cleanup, OptionsAreValidated) {
  CleanupOptions o;
  EXPECT_NO_THROW(o.validate());
  o.knee_min_flexion_deg = 200;
  EXPECT_THROW(o.validate(), df::Error);
  o = {};
  o.contact_height_off_m = 0.01;  // below the "on" height
  EXPECT_THROW(o.validate(), df::Error);
  o = {};
  o.lock_blend_s = std::nan("");
  EXPECT_THROW(o.validate(), df::Error);
}

}  // namespace

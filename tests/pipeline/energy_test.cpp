// The key poses' amplitude: key speed, the scaling of the beat-to-beat motion, the calibration.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "base/error.h"
#include "model/config.h"
#include "motion/math.h"
#include "motion/skeleton.h"
#include "pipeline/energy.h"

namespace {

using df::motion::Pose;
using df::motion::Vec3;

constexpr int kLeftShoulder = 16, kLeftElbow = 18;

// n keys 0.5 s apart: the pelvis travels and turns (which key speed ignores), the left shoulder
// swings about z by `amp` radians alternately, over a slow drift of the elbow.
std::vector<Pose> swinging_keys(int n, double amp, std::vector<double>* times) {
  std::vector<Pose> keys(static_cast<size_t>(n));
  times->clear();
  for (int k = 0; k < n; ++k) {
    Pose& p = keys[static_cast<size_t>(k)];
    p.root_translation_m = {0.3 * k, 0.9, 0};
    p.local_rotations[0] = df::motion::from_axis_angle(Vec3{0, 1, 0}, 0.2 * k);
    p.local_rotations[kLeftShoulder] = df::motion::from_axis_angle(Vec3{0, 0, 1}, (k % 2 ? amp : -amp));
    p.local_rotations[kLeftElbow] = df::motion::from_axis_angle(Vec3{0, 1, 0}, 0.02 * k);
    times->push_back(0.5 * k);
  }
  return keys;
}

double angle_of(const df::motion::Quat& q) { return 2 * std::acos(std::min(1.0, std::abs(q.w))); }

}  // namespace

TEST(Energy, KeySpeedIsTheMeanJointDisplacementPerSecondWithoutThePelvisMotion) {
  std::vector<double> t;
  std::vector<Pose> still = swinging_keys(6, 0, &t);
  for (Pose& p : still) p.local_rotations[kLeftElbow] = {};
  // Only the pelvis moves and turns: no speed.
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(still, t), 0, 1e-9);
  // One joint chain moves: the left arm below the shoulder (elbow, wrist, hand: 3 of 24 joints,
  // and the shoulder's own child offsets) swings by 2 amp every 0.5 s; check against the FK by hand.
  const std::vector<Pose> keys = swinging_keys(6, 0.3, &t);
  double expected = 0;
  const auto& skel = df::motion::smpl_skeleton();
  for (int k = 0; k + 1 < 6; ++k) {
    Pose a = keys[static_cast<size_t>(k)], b = keys[static_cast<size_t>(k + 1)];
    // The displacement does not depend on the pelvis: put both at the origin facing the same way.
    a.root_translation_m = b.root_translation_m = {};
    a.local_rotations[0] = b.local_rotations[0] = {};
    const auto pa = df::motion::forward_kinematics(skel, a).positions_m;
    const auto pb = df::motion::forward_kinematics(skel, b).positions_m;
    double d = 0;
    for (int j = 0; j < df::motion::kNumJoints; ++j) d += df::motion::norm(pb[j] - pa[j]);
    expected += d / df::motion::kNumJoints / 0.5 / 5;
  }
  EXPECT_GT(expected, 0.01);
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(keys, t), expected, 1e-6 * expected);
  // Too few keys: 0; mismatched sizes or times that do not increase: a programming error.
  EXPECT_EQ(df::pipeline::key_speed_m_per_s({keys[0]}, {0.0}), 0);
  EXPECT_THROW(df::pipeline::key_speed_m_per_s(keys, {0.0, 1.0}), df::Error);
  std::vector<double> bad = t;
  bad[3] = bad[2];
  EXPECT_THROW(df::pipeline::key_speed_m_per_s(keys, bad), df::Error);
}

TEST(Energy, ScalingMovesRotationsAwayFromTheirLocalMeanAndLeavesTheRoot) {
  std::vector<double> t;
  const std::vector<Pose> keys = swinging_keys(20, 0.25, &t);
  const std::vector<Pose> same = df::pipeline::scale_key_motion(keys, 1.0);
  const std::vector<Pose> up = df::pipeline::scale_key_motion(keys, 1.6);
  const std::vector<Pose> down = df::pipeline::scale_key_motion(keys, 0.5);
  for (size_t k = 0; k < keys.size(); ++k) {
    for (int j = 0; j < df::motion::kNumJoints; ++j)
      EXPECT_NEAR(df::motion::angle_between(same[k].local_rotations[j], keys[k].local_rotations[j]), 0, 1e-9);
    for (const auto* s : {&up, &down}) {
      EXPECT_EQ((*s)[k].root_translation_m.x, keys[k].root_translation_m.x);
      EXPECT_NEAR(df::motion::angle_between((*s)[k].local_rotations[0], keys[k].local_rotations[0]), 0, 1e-12);
    }
  }
  // Inside the song (a whole window of alternating keys: the local mean is nearly the rest
  // pose) the swing grows and shrinks by the gain; the elbow's slow drift is its own local
  // mean and stays.
  for (size_t k = 6; k + 6 < keys.size(); ++k) {
    const double a = angle_of(keys[k].local_rotations[kLeftShoulder]);
    EXPECT_NEAR(angle_of(up[k].local_rotations[kLeftShoulder]), 1.6 * a, 0.05 * a) << k;
    EXPECT_NEAR(angle_of(down[k].local_rotations[kLeftShoulder]), 0.5 * a, 0.05 * a) << k;
    EXPECT_NEAR(df::motion::angle_between(up[k].local_rotations[kLeftElbow], keys[k].local_rotations[kLeftElbow]), 0,
                1e-3)
        << k;
  }
  EXPECT_GT(df::pipeline::key_speed_m_per_s(up, t), 1.4 * df::pipeline::key_speed_m_per_s(keys, t));
  EXPECT_LT(df::pipeline::key_speed_m_per_s(down, t), 0.6 * df::pipeline::key_speed_m_per_s(keys, t));
}

TEST(Energy, CalibrationBringsTheKeySpeedToTheFitsPrediction) {
  std::vector<double> t;
  const std::vector<Pose> keys = swinging_keys(24, 0.2, &t);
  const double v = df::pipeline::key_speed_m_per_s(keys, t);
  df::model::EnergyCalibration cal;
  // Off: nothing changes.
  std::vector<Pose> k0 = keys;
  EXPECT_EQ(df::pipeline::calibrate_energy(k0, t, cal), 1.0);
  EXPECT_EQ(df::pipeline::key_speed_m_per_s(k0, t), v);
  // target = exp(log_scale) v^exponent
  cal.pairs = 5;
  cal.exponent = 0.5;
  cal.log_scale = std::log(1.3) + 0.5 * std::log(v);  // so the target is 1.3 v
  std::vector<Pose> k1 = keys;
  const double g1 = df::pipeline::calibrate_energy(k1, t, cal);
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k1, t), 1.3 * v, 1e-4 * v);
  EXPECT_GT(g1, 1.2);
  EXPECT_LT(g1, 1.5);
  // A target beyond the largest gain: the largest gain.
  cal.log_scale = std::log(10.0) + 0.5 * std::log(v);
  std::vector<Pose> k2 = keys;
  EXPECT_NEAR(df::pipeline::calibrate_energy(k2, t, cal), cal.max_gain, 1e-12);
  cal.log_scale = std::log(0.01) + 0.5 * std::log(v);
  std::vector<Pose> k3 = keys;
  EXPECT_NEAR(df::pipeline::calibrate_energy(k3, t, cal), 1 / cal.max_gain, 1e-12);
  // Keys that do not move: left alone.
  std::vector<Pose> still(5);
  std::vector<double> ts{0, 1, 2, 3, 4};
  EXPECT_EQ(df::pipeline::calibrate_energy(still, ts, cal), 1.0);
}

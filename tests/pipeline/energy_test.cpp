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

TEST(Energy, LocalKeySpeedsAreWindowedMeansOfTheIntervalSpeeds) {
  std::vector<double> t;
  const std::vector<Pose> keys = swinging_keys(12, 0.3, &t);
  const std::vector<double> s = df::pipeline::interval_speeds_m_per_s(keys, t);
  ASSERT_EQ(s.size(), 11u);
  double mean = 0;
  for (double v : s) mean += v / 11;
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(keys, t), mean, 1e-12);
  // Intervals of equal speed: every local speed is that speed.
  const std::vector<double> flat(11, 0.2);
  for (double v : df::pipeline::local_key_speeds_m_per_s(flat, 12)) EXPECT_NEAR(v, 0.2, 1e-12);
  // One fast interval (index 5, between keys 5 and 6): seen by the keys within 4 of it, most by
  // its own two keys, not at all beyond.
  std::vector<double> one(11, 0.0);
  one[5] = 1.0;
  const std::vector<double> l = df::pipeline::local_key_speeds_m_per_s(one, 12);
  EXPECT_GT(l[5], 0.1);
  EXPECT_NEAR(l[5], l[6], 1e-12);
  EXPECT_GT(l[5], l[3]);
  EXPECT_GT(l[3], 0);
  EXPECT_EQ(l[0], 0);
  EXPECT_EQ(l[11], 0);
  EXPECT_THROW(df::pipeline::local_key_speeds_m_per_s(one, 11), df::Error);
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
      EXPECT_EQ(df::motion::norm((*s)[k].root_translation_m - keys[k].root_translation_m), 0);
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

TEST(Energy, KneesAreNotScaledAndLargeDeviationsDoNotWrap) {
  std::vector<double> t;
  std::vector<Pose> keys = swinging_keys(13, 0.2, &t);
  constexpr int kLeftKnee = 4, kRightHip = 2;
  for (size_t k = 0; k < keys.size(); ++k)
    keys[k].local_rotations[kLeftKnee] = df::motion::from_axis_angle(Vec3{1, 0, 0}, k % 2 ? 0.1 : 0.6);
  // One key's hip 140 degrees forward, the others straight: about 110 degrees from its local
  // mean, which a gain of 2 would take past the half turn (to the other side of the mean).
  keys[6].local_rotations[kRightHip] = df::motion::from_axis_angle(Vec3{1, 0, 0}, 140 * M_PI / 180);
  const std::vector<Pose> up = df::pipeline::scale_key_motion(keys, 2.0);
  const std::vector<Pose> down = df::pipeline::scale_key_motion(keys, 0.5);
  for (size_t k = 0; k < keys.size(); ++k)
    EXPECT_NEAR(df::motion::angle_between(up[k].local_rotations[kLeftKnee], keys[k].local_rotations[kLeftKnee]), 0, 1e-12);
  // Calmed, the knees are (towards their local mean, about 20 degrees: the swing halves).
  for (size_t k = 4; k + 4 < keys.size(); ++k)
    EXPECT_NEAR(df::motion::angle_between(down[k].local_rotations[kLeftKnee], keys[k].local_rotations[kLeftKnee]),
                0.125, 0.03) << k;
  const Vec3 before = df::motion::to_axis_angle(keys[6].local_rotations[kRightHip]);
  const Vec3 after = df::motion::to_axis_angle(up[6].local_rotations[kRightHip]);
  EXPECT_GT(after.x, before.x) << after.x;               // further forward, on the same side
  EXPECT_LT(after.x, 170 * M_PI / 180) << after.x;       // by at most 135 degrees from the mean
}

TEST(Energy, CalibrationBringsTheKeySpeedToTheFitsPrediction) {
  std::vector<double> t;
  const std::vector<Pose> keys = swinging_keys(24, 0.2, &t);
  const double v = df::pipeline::key_speed_m_per_s(keys, t);
  df::model::EnergyCalibration cal;
  // Off: nothing changes.
  std::vector<Pose> k0 = keys;
  EXPECT_EQ(df::pipeline::calibrate_energy(k0, t, cal).mean, 1.0);
  EXPECT_EQ(df::pipeline::key_speed_m_per_s(k0, t), v);
  // target = exp(log_scale) v^exponent
  cal.pairs = 5;
  cal.exponent = 0.5;
  cal.log_scale = std::log(1.3) + 0.5 * std::log(v);  // so the target is 1.3 v
  std::vector<Pose> k1 = keys;
  const df::pipeline::EnergyGains g1 = df::pipeline::calibrate_energy(k1, t, cal);
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k1, t), 1.3 * v, 0.01 * v);
  EXPECT_GT(g1.mean, 1.2);
  EXPECT_LT(g1.mean, 1.6);
  EXPECT_LE(g1.min, g1.mean);
  EXPECT_GE(g1.max, g1.mean);
  // A target beyond the largest gain: every key at the largest gain, the keys scaled by it.
  cal.log_scale = std::log(10.0) + 0.5 * std::log(v);
  std::vector<Pose> k2 = keys;
  const df::pipeline::EnergyGains g2 = df::pipeline::calibrate_energy(k2, t, cal);
  EXPECT_EQ(g2.min, cal.max_gain);
  EXPECT_EQ(g2.max, cal.max_gain);
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k2, t),
              df::pipeline::key_speed_m_per_s(df::pipeline::scale_key_motion(keys, cal.max_gain), t), 1e-12);
  cal.log_scale = std::log(0.01) + 0.5 * std::log(v);
  std::vector<Pose> k3 = keys;
  const df::pipeline::EnergyGains g3 = df::pipeline::calibrate_energy(k3, t, cal);
  EXPECT_EQ(g3.max, 1 / cal.max_gain);
  EXPECT_LT(df::pipeline::key_speed_m_per_s(k3, t), 0.6 * v);
  // Keys that do not move: left alone.
  std::vector<Pose> still(5);
  std::vector<double> ts{0, 1, 2, 3, 4};
  EXPECT_EQ(df::pipeline::calibrate_energy(still, ts, cal).mean, 1.0);
  EXPECT_THROW(df::pipeline::calibrate_energy(still, {0, 1}, cal), df::Error);
}

// generate --energy: the targets times the scale, the gain bounds widened by it; a model without a
// calibration scales its own key speed; 1 changes nothing; a scale outside [0.25, 4] is refused.
TEST(Energy, TheUsersEnergyScaleMultipliesTheTargets) {
  std::vector<double> t;
  const std::vector<Pose> keys = swinging_keys(24, 0.2, &t);
  const double v = df::pipeline::key_speed_m_per_s(keys, t);
  const df::model::EnergyCalibration none;
  for (double scale : {0.5, 1.5}) {
    std::vector<Pose> k = keys;
    const df::pipeline::EnergyGains g = df::pipeline::calibrate_energy(k, t, none, false, false, scale);
    EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k, t), scale * v, 0.02 * v) << scale;
    if (scale > 1) EXPECT_GT(g.mean, 1.3);
    else EXPECT_LT(g.mean, 0.8);
  }
  std::vector<Pose> same = keys;
  EXPECT_EQ(df::pipeline::calibrate_energy(same, t, none, false, false, 1).mean, 1.0);
  EXPECT_EQ(df::pipeline::key_speed_m_per_s(same, t), v);
  // Calibrated to 1.3 v; times 1.6 = 2.08 v, which needs gains above the fit's bound of 2.
  df::model::EnergyCalibration cal;
  cal.pairs = 5;
  cal.exponent = 0.5;
  cal.log_scale = std::log(1.3) + 0.5 * std::log(v);
  std::vector<Pose> k = keys;
  const df::pipeline::EnergyGains g = df::pipeline::calibrate_energy(k, t, cal, false, false, 1.6);
  EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k, t), 1.3 * 1.6 * v, 0.02 * v);
  EXPECT_GT(g.max, cal.max_gain);
  for (double edge : {df::pipeline::kMinEnergyScale, df::pipeline::kMaxEnergyScale}) {
    std::vector<Pose> ke = keys;
    EXPECT_NO_THROW(df::pipeline::calibrate_energy(ke, t, cal, false, false, edge)) << edge;
  }
  // With a hold key at the start: the scale reaches the inner keys, the hold key stays as it is.
  std::vector<Pose> held = keys;
  held[0] = held[1];
  std::vector<double> th = t;
  th[0] = th[1] - 0.01;
  std::vector<Pose> inner(held.begin() + 1, held.end());
  const std::vector<double> ti(th.begin() + 1, th.end());
  df::pipeline::calibrate_energy(held, th, none, true, false, 1.5);
  df::pipeline::calibrate_energy(inner, ti, none, false, false, 1.5);
  EXPECT_EQ(df::motion::angle_between(held[0].local_rotations[kLeftShoulder], keys[1].local_rotations[kLeftShoulder]), 0);
  for (size_t i = 1; i < held.size(); ++i)
    EXPECT_EQ(df::motion::angle_between(held[i].local_rotations[kLeftShoulder], inner[i - 1].local_rotations[kLeftShoulder]),
              0)
        << i;
  for (double bad : {0.2, 4.5, std::nan("")}) {
    std::vector<Pose> kb = keys;
    EXPECT_THROW(df::pipeline::calibrate_energy(kb, t, cal, false, false, bad), df::Error) << bad;
  }
}

// Within a song: local_exponent 1 keeps a calm passage calm beside a lively one; 0 evens them
// out to the song's target; the song's key speed is the target either way.
TEST(Energy, TheLocalExponentEvensOutTheEnergyOverTime) {
  std::vector<double> t;
  std::vector<Pose> keys = swinging_keys(40, 0.12, &t);
  for (size_t k = 20; k < 40; ++k)
    keys[k].local_rotations[kLeftShoulder] = df::motion::from_axis_angle(Vec3{0, 0, 1}, (k % 2 ? 0.3 : -0.3));
  const auto ratio = [&](const std::vector<Pose>& ks) {
    const auto l = df::pipeline::local_key_speeds_m_per_s(df::pipeline::interval_speeds_m_per_s(ks, t), 40);
    return l[30] / l[10];
  };
  const double before = ratio(keys);
  EXPECT_GT(before, 2.0);
  const double v = df::pipeline::key_speed_m_per_s(keys, t);
  df::model::EnergyCalibration cal;
  cal.pairs = 5;
  cal.exponent = 1;
  cal.log_scale = 0;  // the song's target is its own speed
  for (double local : {1.0, 0.0}) {
    cal.local_exponent = local;
    std::vector<Pose> k = keys;
    const df::pipeline::EnergyGains g = df::pipeline::calibrate_energy(k, t, cal);
    EXPECT_NEAR(df::pipeline::key_speed_m_per_s(k, t), v, 0.02 * v) << local;
    if (local == 1) {
      EXPECT_NEAR(ratio(k), before, 0.05 * before);
      EXPECT_NEAR(g.min, 1, 0.05);
      EXPECT_NEAR(g.max, 1, 0.05);
    } else {
      EXPECT_LT(ratio(k), 1.3);
      EXPECT_GT(g.max, 1.3);  // the calm passage up
      EXPECT_LT(g.min, 0.8);  // the lively one down
    }
  }
}

// A hold key (cover_song) a few ms from its neighbour is neither measured nor scaled.
TEST(Energy, HoldKeysAreLeftOut) {
  std::vector<double> t;
  std::vector<Pose> keys = swinging_keys(20, 0.2, &t);
  keys[0].local_rotations[kLeftShoulder] = df::motion::from_axis_angle(Vec3{0, 0, 1}, 1.2);
  t[0] = t[1] - 0.01;
  df::model::EnergyCalibration cal;
  cal.pairs = 5;
  cal.exponent = 0.5;
  cal.log_scale = -1.0;
  std::vector<Pose> held = keys;
  const df::pipeline::EnergyGains gh = df::pipeline::calibrate_energy(held, t, cal, true, false);
  std::vector<Pose> inner(keys.begin() + 1, keys.end());
  const df::pipeline::EnergyGains gi = df::pipeline::calibrate_energy(inner, std::vector<double>(t.begin() + 1, t.end()), cal);
  EXPECT_EQ(gh.mean, gi.mean);
  EXPECT_EQ(df::motion::angle_between(held[0].local_rotations[kLeftShoulder], keys[0].local_rotations[kLeftShoulder]), 0);
  for (size_t k = 1; k < keys.size(); ++k)
    EXPECT_EQ(df::motion::angle_between(held[k].local_rotations[kLeftShoulder], inner[k - 1].local_rotations[kLeftShoulder]), 0);
  // Measured with it, the 0.01 s gap's 50 m/s-scale speed dominates the song's key speed.
  std::vector<Pose> all = keys;
  EXPECT_NE(df::pipeline::calibrate_energy(all, t, cal).mean, gi.mean);
}

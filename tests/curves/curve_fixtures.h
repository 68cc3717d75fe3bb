// Random curves and motions for the curves tests.
#pragma once

#include <random>

#include "curves/tcb.h"
#include "motion/math.h"

namespace df::test {

inline motion::Quat random_small_rotation(std::mt19937& rng, double max_angle_rad) {
  std::normal_distribution<double> n;
  std::uniform_real_distribution<double> u(0, max_angle_rad);
  return motion::from_axis_angle(motion::normalized(motion::Vec3{n(rng), n(rng), n(rng)}), u(rng));
}

struct RandomCurveSpec {
  int num_beats = 8;
  double min_interval_s = 0.3, max_interval_s = 0.8;
  double first_beat_s = 0.2;
  double tcb_range = 0.9;       // t, c, b uniform in [-r, r]
  double u1_lo = 0.1, u1_hi = 0.45, u2_lo = 0.55, u2_hi = 0.9;
  double d_range = 0.05;
  bool zero_continuity = false;
};

// Random key poses (each rotation a bounded step from the previous one) and parameters.
inline curves::RawCurves random_curves(std::mt19937& rng, const RandomCurveSpec& spec = {}) {
  std::uniform_real_distribution<double> U(0, 1);
  auto in = [&](double lo, double hi) { return lo + (hi - lo) * U(rng); };
  curves::RawCurves raw;
  double t = spec.first_beat_s;
  motion::Pose pose;
  for (int j = 0; j < motion::kNumJoints; ++j)
    pose.local_rotations[j] = random_small_rotation(rng, 1.0);
  for (int k = 0; k < spec.num_beats; ++k) {
    raw.beat_times_s.push_back(t);
    t += in(spec.min_interval_s, spec.max_interval_s);
    pose.root_translation_m =
        pose.root_translation_m + motion::Vec3{in(-0.3, 0.3), in(-0.1, 0.1), in(-0.3, 0.3)};
    for (int j = 0; j < motion::kNumJoints; ++j)
      pose.local_rotations[j] =
          motion::normalized(random_small_rotation(rng, 0.6) * pose.local_rotations[j]);
    raw.key_poses.push_back(pose);
  }
  raw.segments.resize(spec.num_beats - 1);
  for (auto& seg : raw.segments) {
    for (auto& p : seg) {
      p.tension = in(-spec.tcb_range, spec.tcb_range);
      p.continuity = spec.zero_continuity ? 0.0 : in(-spec.tcb_range, spec.tcb_range);
      p.bias = in(-spec.tcb_range, spec.tcb_range);
      p.u1 = in(spec.u1_lo, spec.u1_hi);
      p.u2 = in(spec.u2_lo, spec.u2_hi);
      p.d1 = in(-spec.d_range, spec.d_range);
      p.d2 = in(-spec.d_range, spec.d_range);
    }
  }
  return raw;
}

}  // namespace df::test

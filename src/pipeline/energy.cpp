#include "pipeline/energy.h"

#include <cmath>

#include "base/error.h"
#include "eval/motion_metrics.h"
#include "eval/dance_measures.h"
#include "motion/math.h"
#include "motion/skeleton.h"

namespace df::pipeline {

double key_speed_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s) {
  if (keys.size() != times_s.size())
    throw internal_error("key_speed_m_per_s: ", keys.size(), " keys but ", times_s.size(), " times");
  if (keys.size() < 2) return 0;
  eval::ClipJoints joints;
  joints.fps = 1;  // unused: only the positions of each key are read
  joints.positions_m.reserve(keys.size());
  const motion::Skeleton& skel = motion::smpl_skeleton();
  for (const motion::Pose& p : keys) joints.positions_m.push_back(motion::forward_kinematics(skel, p).positions_m);
  const std::vector<motion::PerJoint<motion::Vec3>> free = eval::heading_free_positions(joints);
  double sum = 0;
  for (size_t k = 0; k + 1 < keys.size(); ++k) {
    const double dt = times_s[k + 1] - times_s[k];
    if (!(dt > 0)) throw internal_error("key_speed_m_per_s: key times do not increase at key ", k + 1);
    double disp = 0;
    for (int j = 0; j < motion::kNumJoints; ++j) disp += motion::norm(free[k + 1][j] - free[k][j]);
    sum += disp / motion::kNumJoints / dt;
  }
  return sum / static_cast<double>(keys.size() - 1);
}

std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, double gain) {
  std::vector<motion::Pose> out = keys;
  if (gain == 1) return out;
  const int n = static_cast<int>(keys.size());
  const int h = kEnergyHalfWindowKeys;
  for (int k = 0; k < n; ++k) {
    for (int j = 1; j < motion::kNumJoints; ++j) {
      const motion::Quat& q = keys[static_cast<size_t>(k)].local_rotations[j];
      motion::Quat sum{0, 0, 0, 0};
      for (int i = std::max(0, k - h); i <= std::min(n - 1, k + h); ++i) {
        // Hann weight over the 2h + 1 keys centred on k (ends: the window is cut).
        const double w = 0.5 + 0.5 * std::cos(M_PI * (i - k) / (h + 1));
        motion::Quat r = keys[static_cast<size_t>(i)].local_rotations[j];
        if (motion::dot(r, q) < 0) r = motion::negated(r);
        sum = {sum.x + w * r.x, sum.y + w * r.y, sum.z + w * r.z, sum.w + w * r.w};
      }
      const motion::Quat m = motion::normalized(sum);
      const motion::Vec3 v = motion::to_axis_angle(motion::conjugate(m) * q);
      out[static_cast<size_t>(k)].local_rotations[j] = motion::normalized(m * motion::from_axis_angle(v * gain));
    }
  }
  return out;
}

double calibrate_energy(std::vector<motion::Pose>& keys, const std::vector<double>& times_s,
                        const model::EnergyCalibration& cal) {
  if (!cal.enabled()) return 1;
  const double v = key_speed_m_per_s(keys, times_s);
  if (!(v > 0)) return 1;
  const double target = std::exp(cal.log_scale + cal.exponent * std::log(v));
  const auto speed_at = [&](double gain) { return key_speed_m_per_s(scale_key_motion(keys, gain), times_s); };
  double lo = -std::log(cal.max_gain), hi = std::log(cal.max_gain);
  double gain;
  if (speed_at(std::exp(hi)) <= target) {
    gain = std::exp(hi);
  } else if (speed_at(std::exp(lo)) >= target) {
    gain = std::exp(lo);
  } else {
    // 24 halvings of a log range of at most 2 ln 10: the gain to within 1e-6 relative.
    for (int it = 0; it < 24; ++it) {
      const double mid = 0.5 * (lo + hi);
      (speed_at(std::exp(mid)) < target ? lo : hi) = mid;
    }
    gain = std::exp(0.5 * (lo + hi));
  }
  keys = scale_key_motion(keys, gain);
  return gain;
}

}  // namespace df::pipeline

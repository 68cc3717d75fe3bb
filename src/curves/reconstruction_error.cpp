#include "curves/reconstruction_error.h"

#include <algorithm>
#include <cmath>

#include "curves/fit.h"
#include "motion/skeleton.h"

namespace df::curves {

namespace {

// The running sum, all values, and the largest with where it is (joint, time), of one error.
struct ErrorTally {
  double sum = 0;
  std::vector<double> all;
  void add(double v, int joint, double time_s, double* max, int* max_joint, double* max_time_s) {
    sum += v;
    all.push_back(v);
    if (v > *max) {
      *max = v;
      *max_joint = joint;
      *max_time_s = time_s;
    }
  }
};

}  // namespace

ReconstructionError reconstruction_error(const motion::MotionClip& ref,
                                         const std::function<motion::Pose(double)>& model,
                                         double start_s, double end_s) {
  ReconstructionError e;
  const auto& sk = motion::smpl_skeleton();
  double root_sum = 0;
  ErrorTally rot, fk;
  for (int f = 0; f < ref.num_frames(); ++f) {
    const double t = f / ref.fps;
    if (t < start_s - 1e-9 || t > end_s + 1e-9) continue;
    const motion::Pose& a = ref.frames[f];
    const motion::Pose b = model(t);
    const double root_mm = 1000.0 * motion::norm(a.root_translation_m - b.root_translation_m);
    root_sum += root_mm;
    e.root_max_mm = std::max(e.root_max_mm, root_mm);
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const double deg =
          motion::angle_between(a.local_rotations[j], b.local_rotations[j]) * 180.0 / M_PI;
      rot.add(deg, j, t, &e.rotation_max_deg, &e.rotation_max_joint, &e.rotation_max_time_s);
    }
    const auto wa = motion::forward_kinematics(sk, a), wb = motion::forward_kinematics(sk, b);
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const double mm = 1000.0 * motion::norm(wa.positions_m[j] - wb.positions_m[j]);
      fk.add(mm, j, t, &e.fk_max_mm, &e.fk_max_joint, &e.fk_max_time_s);
    }
    ++e.num_frames;
  }
  if (e.num_frames > 0) {
    e.root_mean_mm = root_sum / e.num_frames;
    e.rotation_mean_deg = rot.sum / (e.num_frames * motion::kNumJoints);
    e.fk_mean_mm = fk.sum / (e.num_frames * motion::kNumJoints);
    // Nearest-rank percentiles.
    auto pct = [](std::vector<double>& v, double q) {
      const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::ceil(q * v.size())) - 1);
      std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
      return v[k];
    };
    e.fk_p95_mm = pct(fk.all, 0.95);
    e.fk_p99_mm = pct(fk.all, 0.99);
    e.rotation_p99_deg = pct(rot.all, 0.99);
  }
  return e;
}

ReconstructionError curves_error(const motion::MotionClip& reference, const Curves& curves) {
  return reconstruction_error(
      reference, [&](double t) { return curves.pose_at(t); }, curves.start_s(), curves.end_s());
}

ReconstructionError linear_error(const motion::MotionClip& reference,
                                 const std::vector<double>& beats) {
  check_fit_input(reference, beats);
  const std::vector<motion::Pose> keys = key_poses_at(reference, beats);
  auto model = [&](double t) {
    auto it = std::upper_bound(beats.begin(), beats.end(), t);
    int k = std::clamp(static_cast<int>(it - beats.begin()) - 1, 0,
                       static_cast<int>(beats.size()) - 2);
    const double s = std::clamp((t - beats[k]) / (beats[k + 1] - beats[k]), 0.0, 1.0);
    motion::Pose p;
    p.root_translation_m = keys[k].root_translation_m +
                           (keys[k + 1].root_translation_m - keys[k].root_translation_m) * s;
    for (int j = 0; j < motion::kNumJoints; ++j) {
      p.local_rotations[j] =
          motion::slerp(keys[k].local_rotations[j], keys[k + 1].local_rotations[j], s);
    }
    return p;
  };
  return reconstruction_error(reference, model, beats.front(), beats.back());
}

}  // namespace df::curves

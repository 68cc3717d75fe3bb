#include "motion/clip.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "base/error.h"

namespace df::motion {

Pose mirrored(const Pose& pose) {
  Pose m;
  m.root_translation_m = {-pose.root_translation_m.x, pose.root_translation_m.y, pose.root_translation_m.z};
  for (int j = 0; j < kNumJoints; ++j) {
    const Quat& q = pose.local_rotations[static_cast<size_t>(mirror_joint(j))];
    m.local_rotations[static_cast<size_t>(j)] = {q.x, -q.y, -q.z, q.w};
  }
  return m;
}

WorldPose forward_kinematics(const Skeleton& s, const Pose& pose) {
  WorldPose w;
  for (int j = 0; j < kNumJoints; ++j) {
    const int p = s.parents[j];
    if (p == kNoParent) {
      w.rotations[j] = pose.local_rotations[j];
      w.positions_m[j] = pose.root_translation_m;
    } else {
      w.rotations[j] = w.rotations[p] * pose.local_rotations[j];
      w.positions_m[j] = w.positions_m[p] + rotate(w.rotations[p], s.rest_offsets_m[j]);
    }
  }
  return w;
}

PerJoint<Quat> world_to_local(const Skeleton& s, const PerJoint<Quat>& world) {
  PerJoint<Quat> local;
  for (int j = 0; j < kNumJoints; ++j) {
    const int p = s.parents[j];
    local[j] = p == kNoParent ? world[j] : normalized(conjugate(world[p]) * world[j]);
  }
  return local;
}

std::string MotionClip::validation_error() const {
  std::ostringstream os;
  if (!std::isfinite(fps) || fps <= 0) {
    os << "frame rate must be a positive number (got " << fps << ")";
    return os.str();
  }
  if (frames.empty()) return "the motion has no frames";
  for (size_t t = 0; t < frames.size(); ++t) {
    const Pose& p = frames[t];
    if (!is_finite(p.root_translation_m)) {
      os << "frame " << t << ": root translation is not finite";
      return os.str();
    }
    for (int j = 0; j < kNumJoints; ++j) {
      const Quat& q = p.local_rotations[j];
      if (!is_finite(q)) {
        os << "frame " << t << ", joint " << smpl_skeleton().names[j] << ": rotation is not finite";
        return os.str();
      }
      if (std::abs(norm(q) - 1.0) > 1e-3) {
        os << "frame " << t << ", joint " << smpl_skeleton().names[j]
           << ": rotation is not a unit quaternion (norm " << norm(q) << ")";
        return os.str();
      }
    }
  }
  return {};
}

void MotionClip::validate(const std::string& source) const {
  auto err = validation_error();
  if (!err.empty()) throw input_error(source, ": ", err);
}

Pose MotionClip::sample(double time_s) const {
  if (frames.empty()) return Pose{};
  const double f = std::clamp(time_s * fps, 0.0, static_cast<double>(frames.size() - 1));
  const size_t i = std::min(static_cast<size_t>(std::floor(f)), frames.size() - 1);
  const size_t k = std::min(i + 1, frames.size() - 1);
  const double a = f - static_cast<double>(i);
  Pose out;
  out.root_translation_m =
      frames[i].root_translation_m + (frames[k].root_translation_m - frames[i].root_translation_m) * a;
  for (int j = 0; j < kNumJoints; ++j) {
    out.local_rotations[j] = slerp(frames[i].local_rotations[j], frames[k].local_rotations[j], a);
  }
  return out;
}

MotionClip MotionClip::resampled(double new_fps) const {
  MotionClip out;
  out.fps = new_fps;
  const int n = static_cast<int>(std::floor(duration_s() * new_fps + 1e-9)) + 1;
  out.frames.reserve(n);
  for (int k = 0; k < n; ++k) out.frames.push_back(sample(k / new_fps));
  return out;
}

void MotionClip::canonicalize_signs() {
  for (size_t t = 1; t < frames.size(); ++t) {
    for (int j = 0; j < kNumJoints; ++j) {
      Quat& q = frames[t].local_rotations[j];
      if (dot(frames[t - 1].local_rotations[j], q) < 0) q = negated(q);
    }
  }
}

std::vector<PerJoint<Vec3>> joint_positions(const Skeleton& s, const MotionClip& clip) {
  std::vector<PerJoint<Vec3>> out;
  out.reserve(clip.frames.size());
  for (const auto& p : clip.frames) out.push_back(forward_kinematics(s, p).positions_m);
  return out;
}

}  // namespace df::motion

// A motion clip: the dense form of a dance (docs/DESIGN.md §2). A pose is the root translation
// (the pelvis's world position, metres) and 24 local rotations; joint positions are derived by
// forward kinematics.
#pragma once

#include <string>
#include <vector>

#include "motion/math.h"
#include "motion/skeleton.h"

namespace df::motion {

struct Pose {
  Vec3 root_translation_m;
  PerJoint<Quat> local_rotations{};  // default: identity (x=y=z=0, w=1)
};

struct WorldPose {
  PerJoint<Vec3> positions_m;
  PerJoint<Quat> rotations;
};

// Forward kinematics: world_rot_j = world_rot_parent * local_j,
// world_pos_j = world_pos_parent + world_rot_parent * offset_j; the root is placed at the root
// translation (ref: ../shared/docs/SPECS.md §6.2, EDGE's FK).
WorldPose forward_kinematics(const Skeleton& skeleton, const Pose& pose);

// The pose reflected in the x = 0 plane (the dancer's left and right exchanged): root x
// negated, each joint takes its mirror_joint's local rotation reflected, (x, y, z, w) ->
// (x, -y, -z, w), i.e. M R M with M = diag(-1, 1, 1). Exact for a left-right symmetric
// skeleton; the unified SMPL skeleton's sides differ by a few millimetres.
Pose mirrored(const Pose& pose);

// Inverse of the rotation part: local rotations from world rotations.
PerJoint<Quat> world_to_local(const Skeleton& skeleton, const PerJoint<Quat>& world_rotations);

struct MotionClip {
  double fps = 0;                 // frames per second, > 0
  std::vector<Pose> frames;       // frame k is at time k / fps seconds

  int num_frames() const { return static_cast<int>(frames.size()); }
  // Time of the last frame, (T - 1) / fps seconds.
  double duration_s() const { return frames.empty() ? 0.0 : (num_frames() - 1) / fps; }

  // Empty when valid, else the first problem found: fps not finite or <= 0, no frames,
  // a non-finite value, or a rotation whose norm is not 1 within 1e-3.
  std::string validation_error() const;
  // Throws input_error("<source>: <problem>") when invalid.
  void validate(const std::string& source) const;

  // The pose at any time (clamped to the clip): lerp of the root, slerp of the rotations.
  Pose sample(double time_s) const;
  // The clip resampled at another frame rate, covering the same duration.
  MotionClip resampled(double new_fps) const;
  // Flips rotation signs along time so consecutive keys have dot >= 0 (per joint).
  void canonicalize_signs();
};

// World joint positions of every frame.
std::vector<PerJoint<Vec3>> joint_positions(const Skeleton& skeleton, const MotionClip& clip);

}  // namespace df::motion

// Analytic two-bone IK on one SMPL leg (hip - knee - ankle) and the knee's hinge limits
// (docs/CLEANUP.md). ref: the analytic two-bone solution by the law of cosines (e.g. Tolani,
// Goswami, Badler 2000, "Real-time inverse kinematics techniques for anthropomorphic limbs";
// D. Holden 2017, "Simple Two Joint IK"), here solved on the knee's own hinge axis (local x) so
// that the knee's bend plane and off-axis swing are kept.
#pragma once

#include "motion/clip.h"
#include "motion/math.h"

namespace df::cleanup {

// The joints of one SMPL leg (SMPL order).
struct Leg {
  int hip, knee, ankle, foot;
};
inline constexpr Leg kLeftLeg{1, 4, 7, 10};
inline constexpr Leg kRightLeg{2, 5, 8, 11};

// Knee hinge: local rotation = R_x(flexion) * swing, swing about an axis perpendicular to x
// (swing-twist decomposition about x). Flexion > 0 bends the knee (the shin swings backwards).
struct KneeAngles {
  double flexion_rad = 0;
  motion::Quat swing;  // unit, axis perpendicular to x
};
KneeAngles knee_angles(const motion::Quat& local_knee);
motion::Quat knee_rotation(double flexion_rad, const motion::Quat& swing);
// Clamps flexion to [min, max] and the swing angle to max_swing (radians).
motion::Quat limit_knee(const motion::Quat& local_knee, double min_flexion_rad, double max_flexion_rad,
                        double max_swing_rad);

struct LegIkOptions {
  double min_flexion_rad = 0;        // the knee stays in [min, max] flexion
  double max_flexion_rad = 2.618;    // 150 degrees
  double max_extension = 0.995;      // the hip-ankle distance stays under this fraction of full reach

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

struct LegIkResult {
  bool reached = false;        // the ankle is at the target (within 1e-6 m)
  double residual_m = 0;       // distance ankle - target after the solve
};

// Places the leg's ankle at `target_ankle_m` (world) by changing the hip's and the knee's local
// rotations of `pose` (the root and every other joint are kept): the knee's flexion about its
// hinge axis (keeping its swing) gives the hip-ankle distance, then the smallest rotation of the
// hip aims the leg at the target. Out of reach, the leg is stretched (or bent) as far as allowed
// towards it. When `ankle_world_rotation` is given, the ankle's local rotation is set so that the
// foot keeps that world orientation. No NaN for any finite input (a straight leg, a target at the
// hip: the leg keeps its direction).
LegIkResult solve_leg(motion::Pose& pose, const Leg& leg, const motion::Vec3& target_ankle_m,
                      const motion::Quat* ankle_world_rotation, const LegIkOptions& options);

// The reach of a leg in `pose`: the smallest and largest hip-ankle distance over the allowed knee
// flexion (the swing kept), metres.
struct Reach {
  double min_m = 0, max_m = 0;
};
Reach leg_reach(const motion::Pose& pose, const Leg& leg, const LegIkOptions& options);

}  // namespace df::cleanup

// Reconstruction errors of fitted curves (or any pose model) against the dense motion they were
// fitted to: root distance, local rotation angles, FK joint positions (fit.h, docs/CURVES.md).
#pragma once

#include <functional>
#include <vector>

#include "curves/tcb.h"
#include "motion/clip.h"

namespace df::curves {

// Reconstruction error of a model against the reference frames inside [start_s, end_s].
struct ReconstructionError {
  int num_frames = 0;
  double root_mean_mm = 0, root_max_mm = 0;          // root (pelvis) position distance
  double rotation_mean_deg = 0, rotation_max_deg = 0;  // local joint rotation angle, 24 joints
  double fk_mean_mm = 0, fk_max_mm = 0;  // world joint positions (FK on the SMPL skeleton)
  double fk_p95_mm = 0, fk_p99_mm = 0;   // percentiles over all joint-frames
  double rotation_p99_deg = 0;           // over all joint-frames
  // Where the maxima are: joint index (SMPL order) and frame time.
  int fk_max_joint = -1, rotation_max_joint = -1;
  double fk_max_time_s = 0, rotation_max_time_s = 0;
};

ReconstructionError reconstruction_error(const motion::MotionClip& reference,
                                         const std::function<motion::Pose(double)>& model,
                                         double start_s, double end_s);
// The curves against the reference, on the frames between the first and last beat.
ReconstructionError curves_error(const motion::MotionClip& reference, const Curves& curves);
// Baseline: linear interpolation of the same key poses (root lerp, rotation slerp).
ReconstructionError linear_error(const motion::MotionClip& reference,
                                 const std::vector<double>& beat_times_s);

}  // namespace df::curves

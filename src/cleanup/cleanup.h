// Motion cleanup of a dense dance (docs/CLEANUP.md): knee hinge limits, per-frame grounding,
// floor-contact detection and foot locking by analytic two-bone IK, every correction blended.
//
//   df::cleanup::CleanupOptions o;                 // defaults: docs/CLEANUP.md
//   df::cleanup::CleanupResult r = df::cleanup::clean_motion(clip, o);   // r.clip, r.report
//
// The steps, in order (each one on the previous one's result):
//  1. knee limits   - flexion about the knee's local x (hinge) softly clamped to
//                     [knee_min_flexion_deg, knee_max_flexion_deg], the off-axis swing to
//                     knee_max_swing_deg (a smooth saturation, so the limit adds no kink).
//  2. grounding     - a per-frame vertical root offset: the lower foot's lowest point (ankle or
//                     toe joint) on the floor, none below it, smoothed while keeping that bound;
//                     jumps (both feet up while the pelvis rises) keep their flight.
//  3. contacts      - per foot, low and slow with hysteresis, at least contact_min_s long.
//  4. foot locking  - during a contact the foot (ankle position and world orientation) is held at
//                     the contact's mean position on the floor, blended in and out over
//                     lock_blend_s; reached by two-bone IK (ik.h); out of reach the pelvis moves
//                     the least needed (smoothed over time).
//  5. floor pass    - what the IK's pelvis moves left below the floor is lifted (smoothly).
// ref: L. Kovar, J. Schreiner, M. Gleicher 2002, "Footskate cleanup for motion capture editing"
// (SCA '02): contacts, planted positions, root adjustment + analytic IK, blended adjustments.
#pragma once

#include <string>
#include <vector>

#include "motion/clip.h"

namespace df::cleanup {

struct CleanupOptions {
  bool limit_knees = true;
  bool ground = true;
  bool lock_feet = true;

  double floor_height_m = 0;

  // 1. Knee hinge (degrees; flexion > 0 bends the knee, the shin going backwards).
  double knee_min_flexion_deg = -5;   // a little hyperextension is anatomical; more is clamped
  double knee_max_flexion_deg = 150;
  double knee_max_swing_deg = 25;     // off-axis (varus/valgus + axial) swing
  double knee_soft_width_deg = 3;     // width of the smooth saturation at the limits

  // 2. Grounding.
  double ground_smooth_sigma_s = 0.04;  // Gaussian smoothing of the offset (the floor bound kept)
  double ground_max_speed_mps = 2.0;    // the grounded pelvis's vertical speed limit (lifts only)
  double jump_min_height_m = 0.06;      // both feet at least this above the local floor ...
  double jump_min_pelvis_rise_m = 0.15; // ... while the pelvis rises at least this on a ballistic
                                        // path (its take-off/middle/landing second difference
                                        // within 0.5 .. 2 times g T^2 / 4 of a T s flight) ...
  double jump_min_s = 0.2;              // ... for this long, and no longer than
  double jump_max_s = 0.8;              // (longer: floating, put on the floor)
  double jump_max_height_m = 1.0;       // feet higher than this above the floor: not a jump

  // 3. Contacts (of a foot's lowest point above the floor, and its horizontal speed).
  double contact_height_on_m = 0.04;
  double contact_height_off_m = 0.07;
  double contact_speed_on_mps = 0.8;
  double contact_speed_off_mps = 1.5;
  double contact_min_s = 0.1;
  // The lower foot is the support foot: low is enough for it (a foot that carries the body does
  // not slide, however fast the raw motion moves it). A contact ends when the leg's hip has
  // travelled this far (horizontally) since the foot was planted: the foot is re-planted (a
  // short step) instead of the body being held back.
  double contact_max_drift_m = 0.25;

  // 4. Locking.
  double lock_blend_s = 0.3;           // blend in before / out after a contact (smootherstep; docs/CLEANUP.md)
  double step_height_m = 0.06;         // lift of the foot between two contacts that overlap
  double max_leg_extension = 0.99;     // of the leg's full reach
  double pelvis_smooth_sigma_s = 0.08; // Gaussian smoothing of the pelvis moves

  // Throws df::usage_error naming the first bad field.
  void validate() const;
};

struct FootContact {
  int foot = 0;           // 0 left, 1 right
  int first_frame = 0;    // inclusive
  int last_frame = 0;     // inclusive
};

struct CleanupReport {
  int knee_frames_limited = 0;     // frames where a knee was outside its limits
  double ground_offset_min_m = 0;  // the grounding offset's range
  double ground_offset_max_m = 0;
  int jumps = 0;
  std::vector<FootContact> contacts;
  double max_pelvis_shift_m = 0;   // the locking's largest pelvis move
  double max_lift_m = 0;           // the floor pass's largest lift
};

struct CleanupResult {
  motion::MotionClip clip;
  CleanupReport report;
};

// The cleaned clip (same fps and frame count). The input must be valid (MotionClip::validate);
// a clip of fewer than 3 frames is returned as it is. Deterministic: the per-frame work runs on
// up to `workers` threads (0: the machine's, at most 4) with the same result for any number.
CleanupResult clean_motion(const motion::MotionClip& clip, const CleanupOptions& options = {}, int workers = 0);
// The same, cleaning `clip` in place of a copy (a long dance: one clip in memory, not two).
CleanupResult clean_motion(motion::MotionClip&& clip, const CleanupOptions& options = {}, int workers = 0);

// Per-frame heights (lowest of ankle / toe) and horizontal speeds of a foot's lowest point, as
// the contact detection sees them (foot 0 left, 1 right).
struct FootTrack {
  std::vector<double> height_m, hspeed_mps;
};
FootTrack foot_track(const std::vector<motion::PerJoint<motion::Vec3>>& joints, int foot, double fps,
                     double floor_height_m);

// Contacts of one foot: enter when low (height < contact_height_on_m) and slow (speed <
// contact_speed_on_mps) or the support foot (not higher than `other`); leave when high
// (> contact_height_off_m), fast (> contact_speed_off_mps) while not the support foot, or drifted
// (the leg's hip `hip_m` farther than contact_max_drift_m horizontally from where it was at the
// contact's start); contacts shorter than contact_min_s are dropped.
std::vector<FootContact> detect_contacts(const FootTrack& track, const FootTrack& other,
                                         const std::vector<motion::Vec3>& hip_m, int foot, double fps,
                                         const CleanupOptions& o);
// Without the other foot (low and slow only) and without drift.
std::vector<FootContact> detect_contacts(const FootTrack& track, int foot, double fps, const CleanupOptions& o);

// Mean |third derivative| of the joint positions (m/s^3), and the largest per-frame value, with
// the clip resampled to `fps` (the dance_check jerk25 measure at 25).
struct Jerk {
  double mean = 0, max = 0;
};
Jerk joint_jerk(const motion::MotionClip& clip, double fps = 25);

}  // namespace df::cleanup

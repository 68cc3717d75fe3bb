// Dance with Melody (Tang, Jia, Mao, ACM MM 2018): the upstream folder layout and its
// retargeting onto the unified SMPL skeleton (docs/DESIGN.md §6, docs/DATA.md).
//
// Upstream layout, one folder per pair:
//   skeletons.json  {"length": T, "center": T x 3, "skeletons": T x 23 x 3}: joint positions in
//                   centimetres relative to `center` (world = skeletons[t][j] + center[t]),
//                   y up, 25 fps.
//   config.json     {"start_position": S, "end_position": E}: the dance covers song time S/25 s
//                   to E/25 s; motion frame k is taken to sit at song time (S + k) / 25 s.
//   audio.mp3       the whole song.
//
//   df::data::DwmSequence seq = df::data::read_dwm_sequence("DANCE_W_1");
//   df::data::RetargetResult r = df::data::retarget_dwm(seq);          // SMPL, metres, 25 fps
//   df::data::RetargetReport q = df::data::evaluate_retarget(seq, r);  // angle / mm errors
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "motion/clip.h"
#include "motion/math.h"
#include "motion/skeleton.h"

namespace df::data {

inline constexpr int kDwmJoints = 23;
inline constexpr double kDwmFps = 25.0;  // ref: upstream README (data/dance_with_melody)

// Indices of the 23 Dance with Melody points (names are not given upstream; chains from the
// upstream drawing code, sides and toe/heel measured, see docs/DATA.md). Side A (3-11) is the
// dancer's right, side B (12-20) the left, in the data's own right-handed y-up frame.
namespace dwm {
inline constexpr int kHeadRight = 0, kHeadLeft = 1, kLowerSpine = 2;
inline constexpr int kRShoulder = 3, kRElbow = 4, kRForearm = 5, kRWrist = 6;
inline constexpr int kRHip = 7, kRKnee = 8, kRAnkle = 9, kRHeel = 10, kRToe = 11;
inline constexpr int kLShoulder = 12, kLElbow = 13, kLForearm = 14, kLWrist = 15;
inline constexpr int kLHip = 16, kLKnee = 17, kLAnkle = 18, kLHeel = 19, kLToe = 20;
inline constexpr int kLForearmMarker = 21, kRHandMarker = 22;
}  // namespace dwm

using DwmFrame = std::array<motion::Vec3, kDwmJoints>;

struct DwmSequence {
  std::string name;                  // the folder's name ("DANCE_W_1")
  std::filesystem::path dir;         // the folder
  std::filesystem::path audio_path;  // dir / "audio.mp3" (existence checked by the reader)
  int start_position = 0;            // config.json, 25-fps frames of the song
  int end_position = 0;
  double fps = kDwmFps;
  std::vector<DwmFrame> positions_cm;  // world positions (skeleton + center), source frame, cm

  // Song time of motion frame 0 under the upstream reading, seconds.
  double nominal_start_s() const { return start_position / kDwmFps; }
};

// Reads skeletons.json and config.json of one pair folder and checks that audio.mp3 exists.
// Throws df::input_error naming the offending file for: a missing file, malformed JSON, a
// missing key, "length" not matching the arrays, a frame without 23 points of 3 numbers, a
// non-finite number, start_position > end_position or negative, or fewer than 2 frames.
DwmSequence read_dwm_sequence(const std::filesystem::path& dir);

struct RetargetOptions {
  // Put the floor at y = 0 frame by frame: the data's floor drifts upward within most sequences
  // (one shift per sequence left 30 of 34 pairs more than 10 cm off by their end), so each
  // frame's root height is shifted by the floor estimated where the dancer stands then (see
  // per_frame_floor_m). When false the data's own height is kept (its floor is near y = 5 cm).
  bool floor_to_zero = true;
  // The per-frame floor: the floor_percentile of the lowest SMPL foot point (L/R_Ankle,
  // L/R_Foot) over a centred window of floor_window_s, then smoothed by a triangular kernel of
  // half-width floor_smooth_s (so the correction adds no visible vertical motion).
  double floor_window_s = 2.0;
  double floor_percentile = 0.10;
  double floor_smooth_s = 1.0;
  // Solve on the SMPL skeleton scaled to the dancer's mean bone lengths, aiming each limb bone
  // from its parent's solved position at the observed child (the data's bone lengths jitter by
  // several cm from frame to frame; aiming keeps that from accumulating down the chains: lower
  // position error, slightly larger bone-direction error). False: every bone takes the observed
  // bone's direction exactly.
  bool aim_at_positions = true;

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

struct RetargetResult {
  motion::MotionClip clip;           // SMPL skeleton, metres, fps = the sequence's fps
  // Added to each frame's root y (all 0 when floor_to_zero is off); floor_shift_m is their median.
  std::vector<double> floor_shift_per_frame_m;
  double floor_shift_m = 0;
  // The data's floor drift that the per-frame shift removed: max - min of the shifts, metres.
  double floor_drift_m = 0;
  // What is left after the shift: max - min over the sequence of the floor estimated again on
  // the result with a 4 s window (5th percentile of the lowest foot point), metres.
  double residual_floor_drift_m = 0;
};

// The floor height per frame (metres, in the clip's frame): the `percentile` of the lowest
// SMPL foot point (L/R_Ankle, L/R_Foot) over a centred window of window_s (clamped at the ends),
// smoothed by a centred moving average of half-width smooth_s applied twice (a triangular
// kernel; 0 = no smoothing). A dancer has a foot on the floor in most frames of any window of a
// few seconds, so a low percentile there is the floor under them.
std::vector<double> per_frame_floor_m(const motion::MotionClip& clip, double window_s, double percentile,
                                      double smooth_s);

// Retargets the 23 positions to the unified SMPL skeleton (motion::smpl_skeleton()): analytic
// IK, per joint the rotation that takes the rest bone direction to the observed one, with the
// twist from the limb plane (knee / elbow hinge, foot plane, hip and shoulder lines, the two
// head points); spine1-3 share the pelvis-to-chest rotation equally; collars, wrists, hands,
// feet and head keep identity local rotations (the data has nothing to drive them). Root
// translation: the pelvis, placed so that SMPL's hip-joint midpoint is at the observed one
// (cm -> m). Consecutive rotations are sign-canonicalised. Deterministic, no failure modes on a
// validated sequence.
RetargetResult retarget_dwm(const DwmSequence& seq, const RetargetOptions& options = {});

// Quality of a retargeting against its observed points.
struct RetargetReport {
  int frames = 0;
  // Angle between each observed bone direction and the retargeted one (hip line, thighs,
  // shins, ankle->toe, shoulder line, upper arms, forearms, hip-mid->shoulder-mid,
  // shoulder-mid->head), degrees, over all bones and frames.
  double mean_bone_angle_deg = 0;
  double p95_bone_angle_deg = 0;
  // Joint position error with the SMPL skeleton's bones scaled to the dancer's mean bone
  // lengths (per sequence), over hips, knees, ankles, toes, shoulders, elbows, wrists and the
  // head, millimetres.
  double mean_position_error_mm = 0;
  double p95_position_error_mm = 0;
  // The same with the bones scaled to each frame's own observed lengths (isolates the solver's
  // error from the data's bone-length jitter, which a rigid skeleton cannot follow).
  double mean_position_error_frame_scaled_mm = 0;
  // The same, per bone (kBoneNames order) and per joint (kJointNames order).
  std::vector<double> bone_angle_deg, joint_error_mm;
  // The dancer's mean bone lengths / SMPL's, for the record (thigh, shin, upper arm, forearm).
  double scale_leg = 1, scale_arm = 1;
};
inline constexpr const char* kBoneNames[] = {
    "hip line", "L thigh", "R thigh", "L shin", "R shin", "L foot", "R foot", "shoulder line",
    "L upper arm", "R upper arm", "L forearm", "R forearm", "torso", "neck+head"};
inline constexpr const char* kJointNames[] = {
    "L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Foot", "R_Foot",
    "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "Head"};
RetargetReport evaluate_retarget(const DwmSequence& seq, const RetargetResult& result);

// read_dwm_sequence + retarget_dwm: the clip `danceformer convert --from dwm` exports.
motion::MotionClip read_dwm_motion(const std::filesystem::path& dir,
                                   const RetargetOptions& options = {});

}  // namespace df::data

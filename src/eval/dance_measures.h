// Dance-quality and physical-plausibility measures: what a viewer notices in
// a dance, beside the paper's metrics (motion_metrics.h). The independent reference is
// ../shared/tools/dance_check.py with dance_quality.py (Python); every measure here follows its
// definition there (named in each comment) and docs/METRICS.md §"Dance quality and physical
// measures" defines them. The figures of real dancers are those printed by dance_check.py --help.
//
//   df::eval::ClipJoints j60 = df::eval::clip_joints(clip, df::eval::kDanceMeasuresFps, "a");
//   df::eval::ClipJoints j25 = df::eval::clip_joints(clip, df::eval::kJerkFps, "a");
//   df::eval::DanceMeasures m = df::eval::dance_measures(j60, &j25, music_beats_s);
//
// Positions are world joint positions (forward kinematics), y up, metres; the functions take a
// clip's joints at any fps (the rows use 60 fps, kDanceMeasuresFps, as dance_check.py does).
// "Pelvis-relative, heading removed" positions are heading_free_positions(). A measure that is
// undefined (no beats, no floor contact, a constant motion) is NaN. Thread safety: pure functions.
#pragma once

#include <vector>

#include "motion/clip.h"

namespace df::eval {

struct ClipJoints;  // motion_metrics.h

inline constexpr double kDanceMeasuresFps = 60;  // dance_check.py samples the .glb at 60 fps
inline constexpr double kJerkFps = 25;           // jerk25: dance_check.py samples at 25 fps

// The measures of one clip, or their mean over the clips of a row (NaN where undefined).
struct DanceMeasures {
  // Dance quality.
  double limb_m_per_s = 0;      // mean joint speed, pelvis-relative, heading removed
  double jerk25_m_per_s3 = 0;   // mean |third difference| at 25 fps, times 25^3
  double beat_disp_m = 0;       // mean joint displacement between consecutive beats
  double path_ratio = 0;        // median path length / straight line between beats, >= 1
  double period_per_beat = 0;   // dominant speed period / median beat interval
  double minima_per_s = 0;      // minima of the smoothed mean joint speed per second
  double bc01 = 0;              // BC, sigma 0.1 s, smoothed-speed minima vs beats, in [0, 1]
  double bc01_chance = 0;       // the same BC with randomly phase-shifted beats
  // Physical plausibility.
  double below_frac = 0;        // frames with a foot point > 2 cm below y = 0
  double air_frac = 0;          // frames with both feet > 10 cm above y = 0
  double slide_m_per_s = 0;     // median horizontal speed of a foot in floor contact
  double hip_max_m_per_s = 0;   // largest pelvis speed
  double knee_hyper_frac = 0;   // frames with a knee bent backwards > 10 degrees
};

// One measure for output: JSON key, table header, unit, member.
struct DanceMeasureField {
  const char* key;
  const char* header;
  const char* unit;
  double DanceMeasures::*member;
};
// All measures in table order.
const std::vector<DanceMeasureField>& dance_measure_fields();

// All measures of one clip. at60: the clip's joints (at kDanceMeasuresFps for the reference
// figures); at25: the clip at kJerkFps for jerk25 (nullptr or fewer than 4 frames: NaN).
// music_beats_s: seconds from frame 0; the beat measures (beat_disp, path_ratio,
// period_per_beat, bc01, bc01_chance) need more than 3 beats, as dance_check.py does, else NaN.
DanceMeasures dance_measures(const ClipJoints& at60, const ClipJoints* at25,
                             const std::vector<double>& music_beats_s);
// The mean of each measure over the clips, NaN values left out (dance_check.py's last line).
DanceMeasures mean_dance_measures(const std::vector<DanceMeasures>& clips);

// ---- The measures one by one ----

// Pelvis-relative positions rotated about y so that forward = left x up, left = L_Hip - R_Hip
// (joints 1, 2), is +z (dance_quality.py heading(), normalized_pose()).
std::vector<motion::PerJoint<motion::Vec3>> heading_free_positions(const ClipJoints& joints);

// Mean over frames and joints of the heading-free joint speed by central differences, the end
// frames copying their neighbours (dance_quality.py joint_speed(); dance_check.py "limb"). m/s.
double limb_speed_m_per_s(const ClipJoints& joints);

// The world mean joint speed per frame (mean_joint_speed() with the end frames copied, T values)
// smoothed by a Gaussian of sigma 1/12 s, mode reflect (dance_quality.py kin_beats(),
// autocorr_period()). m/s.
std::vector<double> smoothed_mean_joint_speed(const ClipJoints& joints);
// Times (s) of the strict local minima of smoothed_mean_joint_speed() (kin_beats()).
std::vector<double> smoothed_speed_minima_s(const ClipJoints& joints);

// The lag (s) of the highest strict local maximum, within [lo_s, hi_s], of the normalised
// autocorrelation of the mean-removed smoothed_mean_joint_speed() (dance_quality.py
// autocorr_period()). NaN when there is none or the speed is constant.
double dominant_speed_period_s(const ClipJoints& joints, double lo_s = 0.25, double hi_s = 3.0);

// The median of the intervals between consecutive beats (numpy.median(diff(beats))); NaN for
// fewer than 2 beats.
double median_beat_interval_s(const std::vector<double>& beats_s);

// The frames of the beats strictly inside (0, duration): round(t * fps) (half to even, as
// numpy.round) clipped to [0, T-1] (dance_check.py measure()).
std::vector<int> beat_frames(const ClipJoints& joints, const std::vector<double>& beats_s);
// Mean over consecutive beat frames and joints of |q[b_{k+1}] - q[b_k]|, q the heading-free
// positions (dance_check.py "beat"). m. NaN for fewer than 2 beat frames.
double beat_displacement_m(const ClipJoints& joints, const std::vector<double>& beats_s);
// Per joint and consecutive beat frames, the heading-free path length over the frames between
// them divided by the straight-line distance; intervals with a straight line under
// min_straight_m are skipped; the median of the ratios (no dance_check.py column).
double beat_path_ratio(const ClipJoints& joints, const std::vector<double>& beats_s,
                       double min_straight_m = 0.01);

// dance_quality.py beat_alignment(): music beats restricted to (0.5 s, duration - 0.5 s); BC
// (sigma 0.1 s) of smoothed_speed_minima_s() against them; the chance level is the mean BC over
// 30 shifts of those beats by u ~ uniform[0, median beat interval) drawn from numpy's
// RandomState(0) (MT19937 seeded 0, 53-bit doubles), so that the figure is the reference's own.
struct BeatAlignment {
  double bc01 = 0;
  double bc01_chance = 0;
  double minima_per_s = 0;  // number of minima / duration ((T - 1) / fps)
};
BeatAlignment beat_alignment(const ClipJoints& joints, const std::vector<double>& beats_s,
                             double sigma_s = 0.1, int shifts = 30);

// dance_quality.py foot_stats() with the floor y = 0. Foot points: L_Ankle 7, L_Foot 10,
// R_Ankle 8, R_Foot 11; a foot's lowest point is its ankle or toe, whichever is lower.
struct FootMeasures {
  double below_frac = 0;     // frames with min foot point y < -0.02 m
  double air_frac = 0;       // frames with min foot point y > 0.10 m (both feet up)
  double slide_m_per_s = 0;  // median over both feet's contact frames (lowest point < 0.05 m) of
                             // the lowest joint's horizontal central-difference speed; NaN when
                             // no contact
};
FootMeasures foot_measures(const ClipJoints& joints);

// max_t |p0[t+1] - p0[t]| * fps, p0 the pelvis (dance_check.py "hip"). m/s.
double hip_max_speed_m_per_s(const ClipJoints& joints);

// Fraction of frames where a knee (joints 4, 5) has a twist about its local x axis,
// 2 atan2(q.x, q.w) wrapped to [-pi, pi), below -threshold_deg (dance_quality.py
// quat_twist_angle(), joint_angles() knee_hyperext_gt10_frac).
double knee_hyperextension_frac(const ClipJoints& joints, double threshold_deg = 10);

}  // namespace df::eval

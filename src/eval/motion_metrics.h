// The dance metrics of the DanceFormer paper (NPSS, PFD, VFD, PVar, BC) and of the AIST++
// protocol (FID_k, FID_g, Div_k, Div_g, BAS), plus foot skating and mean jerk
// (docs/DESIGN.md §9, ../shared/docs/METRICS.md; every choice is written down in docs/METRICS.md).
//
//   df::eval::MetricsOptions opt;            // fps 60, sigma 0.05 s, reference quirks on
//   std::vector<df::eval::EvalClip> gen = ..., ref = ...;   // paired by index
//   df::eval::MetricsRow row = df::eval::compute_metrics_row("danceformer", gen, ref, opt);
//   df::eval::MetricsRow gt  = df::eval::compute_ground_truth_row(ref, opt);
//   df::eval::write_metrics_json("metrics.json", {opt, {gt, row}});
//
// Every clip is resampled to options.fps first, then joint positions come from forward
// kinematics on the unified SMPL skeleton (motion::smpl_skeleton()), y up, metres.
// A metric that is undefined for the given input (too few clips, no music beats) is NaN; the
// JSON writer writes it as null and the table prints "-".
// Errors: df::Error (kInput) naming the clip for an invalid clip, a clip shorter than
// kMinFrames, mismatched list sizes or a bad option. Thread safety: all functions are pure.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "eval/dance_measures.h"
#include "motion/clip.h"

namespace df::eval {

// The shortest clip the metrics accept (the kinetic features need 3 frames, jerk 4).
inline constexpr int kMinFrames = 4;

// One motion to evaluate, with the music it dances to.
struct EvalClip {
  std::string name;                   // for messages (usually the file stem)
  motion::MotionClip motion;          // any fps; resampled to MetricsOptions::fps
  std::vector<double> music_beats_s;  // music beat times, seconds from motion frame 0
};

struct MetricsOptions {
  double fps = 60;  // evaluation frame rate: every clip is resampled to it (> 0)
  // BC (paper Eq. 1): Gaussian width in seconds (the paper's 3 frames at 60 fps).
  double bc_sigma_s = 0.05;
  // BC: Gaussian smoothing (seconds) of the mean joint speed before its local minima are taken;
  // 0 = none (the paper states none).
  double bc_speed_smoothing_s = 0;
  // NPSS: false = the official code's quirk (power = Re(FFT)^2, because its coefficient array is
  // real); true = the corrected |FFT|^2.
  bool npss_complex_power = false;
  // FID_k: false = the reference's energy-expenditure bug (v1 = p[i] - p[i-1] / dt);
  // true = the corrected (p[i] - p[i-1]) / dt.
  bool kinetic_corrected = false;
  // FID_g: false = the reference's quirks (time per frame 1/120 s whatever the fps, and
  // move() ignoring its 4th joint); true = 1/fps and move() using j4 as the moving point.
  bool geometric_corrected = false;
  // BAS: false = the Bailando reference's kernels in frames at the evaluation fps (speed
  // smoothing sigma 5 frames, alignment sigma 3 frames); true = the same kernels in seconds as
  // at 60 fps (1/12 s and 0.05 s) so they hold at any fps.
  bool bas_kernels_in_seconds = false;
  // Foot skating: false = LODGE's |mean(v_x, v_z)| per joint; true = the horizontal speed
  // norm. The threshold is LODGE's 0.01 m per frame at its 30 fps, i.e. 0.3 m/s.
  bool foot_skating_corrected = false;
  double foot_skating_speed_m_per_s = 0.3;
  // Frechet distance eps fallback (../shared/docs/SPECS.md §7).
  double fd_eps = 1e-6;

  // Throws usage_error for a non-finite or non-positive fps / sigma, or a negative smoothing.
  void validate() const;
};

// One row of the table; NaN where undefined.
struct MetricsRow {
  std::string name;
  double npss = 0;          // dimensionless; lower is better
  double pfd = 0;           // m^2; lower is better
  double vfd = 0;           // (m/s)^2; lower is better
  double pvar = 0;          // m^2; higher is better
  double bc = 0;            // in [0, 1]; higher is better
  double fid_k = 0;         // dimensionless (standardised features); lower is better
  double fid_g = 0;         // dimensionless; lower is better
  double div_k = 0;         // dimensionless; closer to ground truth is better
  double div_g = 0;         // dimensionless
  double bas = 0;           // in [0, 1]; higher is better
  double foot_skating = 0;  // ratio of sliding to contact frames in [0, 1]; lower is better
  double jerk = 0;          // m/s^3; lower is smoother
  // Dance-quality and physical measures (dance_measures.h), each the mean over the row's clips
  // (NaN values left out), with every clip at kDanceMeasuresFps whatever MetricsOptions::fps.
  DanceMeasures dance;
};

// Generated vs reference, paired by index (generated[i] dances to the music of reference[i];
// NPSS uses the pairs, the distribution metrics the two sets). BC and BAS use each generated
// clip's music_beats_s. Throws input_error when the lists are empty or differ in size.
MetricsRow compute_metrics_row(const std::string& name, const std::vector<EvalClip>& generated,
                               const std::vector<EvalClip>& reference,
                               const MetricsOptions& options = {});
// The ground-truth row "ground_truth": the metrics that make sense for the references alone
// (PVar, BC, Div_k, Div_g, BAS, foot skating, jerk); NPSS, PFD, VFD, FID_k, FID_g are NaN.
MetricsRow compute_ground_truth_row(const std::vector<EvalClip>& reference,
                                    const MetricsOptions& options = {});

// A system to evaluate: its name (the table row, e.g. "danceformer", "curve_to_frames") and
// its clips, paired by index with the reference list.
struct SystemClips {
  std::string name;
  std::vector<EvalClip> clips;
};

struct MetricsReport;
// The whole table: the "ground_truth" row first, then one row per system, in order. Every
// `evaluate` mode (motion folders, or the held-out split with a model) ends here.
MetricsReport evaluate_systems(const std::vector<EvalClip>& reference,
                               const std::vector<SystemClips>& systems,
                               const MetricsOptions& options = {});

// ---- The metrics one by one (the row functions use these; exposed for tests and tools). ----

// A clip's joint data at its own fps: world joint positions (FK) and sign-canonicalised local
// rotations (frame 0 with w >= 0, then dot >= 0 along time).
struct ClipJoints {
  double fps = 0;
  std::vector<motion::PerJoint<motion::Vec3>> positions_m;
  std::vector<motion::PerJoint<motion::Quat>> rotations;
  int num_frames() const { return static_cast<int>(positions_m.size()); }
};
// Validates (input_error naming `source`), resamples to fps when it differs, runs FK.
// with_rotations = false: positions only (what kinematic_beats_s needs; half the memory).
ClipJoints clip_joints(const motion::MotionClip& clip, double fps, const std::string& source,
                       bool with_rotations = true);

using FeatureSequence = std::vector<std::vector<double>>;  // T x D

// NPSS of the official implementation (cr7anand/neural_temporal_models metrics.py): per
// sequence and dimension, the full FFT's power normalised by its total, its CDF over frequency,
// EMD = L1 distance of the CDFs; the average of EMD weighted by the ground truth's total power.
// gt[s] and pred[s] must have the same T x D shape. NaN when every weight is 0.
double npss(const std::vector<FeatureSequence>& gt, const std::vector<FeatureSequence>& pred,
            bool complex_power);
// One sequence pair s of npss: adds its power-weighted EMD to `weighted` and its weight to
// `total_weight` (npss = weighted / total_weight over all pairs), so that a caller need not hold
// every pair's features at once.
void npss_accumulate(const FeatureSequence& gt, const FeatureSequence& pred, bool complex_power,
                     size_t s, double& weighted, double& total_weight);
// The paper's T x N x 7 joint space: per joint the local rotation quaternion (x, y, z, w) and
// the joint position relative to the clip's frame-0 root position (metres): T x 168.
FeatureSequence npss_features(const ClipJoints& joints);

// PFD features: per frame, the joint positions relative to that frame's root (pelvis), 72-d, m.
FeatureSequence position_features(const ClipJoints& joints);
// VFD features: per frame pair, the world joint velocities (p[t+1] - p[t]) * fps, 72-d, m/s.
FeatureSequence velocity_features(const ClipJoints& joints);

// PVar: for each time index t < min length, the variance across the clips (ddof 0) of each
// joint position (relative to the clip's frame-0 root), summed over x, y, z, averaged over
// joints and t. m^2. NaN for fewer than 2 clips.
double position_variance(const std::vector<ClipJoints>& clips);

// Mean joint speed by central differences, s[t] = mean_j |p[t+1] - p[t-1]| * fps / 2, for
// t = 1 .. T-2 (index t-1 of the result), m/s.
std::vector<double> mean_joint_speed(const ClipJoints& joints);
// Kinematic beats (seconds): local minima of the mean joint speed (optionally Gaussian-smoothed,
// sigma in seconds): strict minima, and a flat run of equal values lower than both neighbours
// counts once, at its centre. Values within 1e-9 of the peak speed count as equal (rounding).
std::vector<double> kinematic_beats_s(const ClipJoints& joints, double smoothing_s = 0);
// Paper Eq. 1 averaged over the music beats in [0, duration_s]:
// mean over t_y of exp(-min_x |t_x - t_y|^2 / (2 sigma^2)); a music beat with no kinematic beat
// scores 0. NaN when no music beat lies in [0, duration_s].
double beat_consistency(const std::vector<double>& kinematic_beats_s,
                        const std::vector<double>& music_beats_s, double sigma_s,
                        double duration_s);

// AIST++ kinetic features (aist_plusplus features/kinetic.py), 72-d: per joint [KE_h, KE_v, EE]
// with dt = 1 / fps, window 2, y up, on positions relative to the frame-0 root (Bailando).
std::vector<double> kinetic_features(const ClipJoints& joints, bool corrected);
// AIST++ geometric ("manual") features (features/manual.py after 091f00b), 32-d in [0, 1].
std::vector<double> geometric_features(const ClipJoints& joints, bool corrected);

// FID with the reference set's standardisation (Bailando metrics_new.py): both sets are mapped
// to (x - mean_ref) / (std_ref + 1e-10) (std with ddof 0), then the Frechet distance.
// NaN when either set has fewer than 2 samples. Logs a warning (base/log.h) when a reference
// feature has zero spread: the reference code's std + 1e-10 then scales differences by 1e10.
double standardized_fid(const std::vector<std::vector<double>>& generated,
                        const std::vector<std::vector<double>>& reference, double eps);
// Div: mean pairwise Euclidean distance among `features` after standardising with
// `reference`'s mean and std (Bailando calculate_avg_distance). NaN for fewer than 2 samples.
double standardized_diversity(const std::vector<std::vector<double>>& features,
                              const std::vector<std::vector<double>>& reference);

// Strict local minima, indices 1 .. n-2 (scipy.signal.argrelextrema(x, np.less), order 1).
std::vector<int> strict_local_minima(const std::vector<double>& x);
// The mean of the values that are not NaN; NaN when there is none.
double mean_ignoring_nan(const std::vector<double>& v);

// scipy.ndimage.gaussian_filter1d(x, sigma) with mode 'reflect' and truncate 4.0.
std::vector<double> gaussian_filter_reflect(const std::vector<double>& x, double sigma);

// BAS as Bailando utils/beat_align_score.py computes it for one clip: v[t] = mean_j |p[t+1] -
// p[t]|, Gaussian-smoothed (sigma 5 frames), motion beats = argrelextrema(v, np.less); music
// beats = round(t_s * fps) restricted to [0, T-1), duplicates merged; score = mean over music
// beats of exp(-min_m (m - b)^2 / (2 * 3^2)) in frames (0 when there is no motion beat).
// NaN when no music beat lies in the clip.
double beat_align_score(const ClipJoints& joints, const std::vector<double>& music_beats_s,
                        bool kernels_in_seconds);

// Foot skating (LODGE metric/foot_skating.py): the motion is lifted so that the frame-0 toes
// touch y = 0 (their mean when within 2 cm of each other, else the lower); a foot is in contact
// when its ankle is <= 0.08 m and its toe <= 0.05 m high; it slides when, in contact, its ankle
// or toe moves horizontally faster than the threshold. Per foot: sliding / contact frames
// (NaN when never in contact).
struct FootSkating {
  double left_ratio = 0;
  double right_ratio = 0;
};
FootSkating foot_skating(const ClipJoints& joints, bool corrected, double speed_m_per_s);

// Mean jerk: the mean over frames and joints of |p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| * fps^3,
// m/s^3 (also returns the number of terms, for pooling over clips).
double mean_jerk(const ClipJoints& joints, long long* num_terms = nullptr);

// ---- Output ----

// Units of each metric key (with the kernels the options give), as written to the JSON.
std::vector<std::pair<std::string, std::string>> metric_units(const MetricsOptions& options);

struct MetricsReport {
  MetricsOptions options;
  std::vector<MetricsRow> rows;
};

// {"fps": N, "units": {...}, "settings": {...}, "rows": [{"name": ..., "npss": x, ...}]};
// NaN is written as null.
std::string metrics_json(const MetricsReport& report);
void write_metrics_json(const std::filesystem::path& path, const MetricsReport& report);
// Reads what write_metrics_json wrote (null -> NaN). Throws input_error naming the file for a
// missing file, bad JSON, or a missing / mistyped key; a missing dance-measure key (a file
// written before they existed) reads as NaN.
MetricsReport read_metrics_json(const std::filesystem::path& path);

// Two fixed-width tables: the paper's metrics like its Tables 2-4, then "dance quality and
// physical measures" (dance_measures.h), with the fps, units and settings under them.
std::string format_metrics_table(const MetricsReport& report);

}  // namespace df::eval

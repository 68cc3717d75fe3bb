// Configuration of the DanTrans networks (docs/DESIGN.md §5) and of a model file. Torch-free: the
// CLI, the trainer and the generator read and write it without including LibTorch.
//
//   df::model::ModelConfig cfg = df::model::default_model_config("default");
//   cfg.validate();                        // throws df::model_error on a bad field
//   std::string text = to_json_text(cfg);  // what the model file stores
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "audio/features.h"
#include "curves/tcb.h"
#include "motion/skeleton.h"

namespace df::model {

inline constexpr int kNumJoints = motion::kNumJoints;  // 24 SMPL joints
// Stage 1 output per joint: 3 position + 4 quaternion (x, y, z, w). The root's 3 position
// slots hold the root translation (pelvis world position, m); every other joint's hold its
// position relative to the pelvis (world frame, m), an auxiliary target (docs/DESIGN.md §5).
inline constexpr int kKeyPosePerJoint = 7;
inline constexpr int kKeyPoseDim = kNumJoints * kKeyPosePerJoint;  // 168
// Stage 2 output: 7 TCB parameters (tension, continuity, bias, u1, d1, u2, d2; docs/DESIGN.md §4)
// for each of the 99 curves of a segment, in curves/tcb.h's curve order (0..2 = root
// translation x, y, z; 3 + 4 j + c = joint j's rotation component c (x, y, z, w)). Flat
// layout: curve k's parameters at [7 k, 7 k + 7) (encode_curve_params, formats.h).
inline constexpr int kParamsPerCurve = curves::kNumParams;                // 7
inline constexpr int kNumCurves = curves::kNumCurves;                     // 99
inline constexpr int kCurveParamDim = kNumCurves * kParamsPerCurve;       // 693
inline constexpr int kRootExtraParams = 3 * kParamsPerCurve;              // 21
inline constexpr int kCurveParamsPerJoint = 4 * kParamsPerCurve;          // 28
// The inner-knot offsets d1, d2 of every curve in that layout (parameters 4 and 6 of a curve).
inline constexpr int kNumOffsetParams = 2 * kNumCurves;                   // 198
inline constexpr std::array<int, kNumOffsetParams> kOffsetParamIndices = [] {
  std::array<int, kNumOffsetParams> idx{};
  for (int c = 0; c < kNumCurves; ++c) idx[2 * c] = c * kParamsPerCurve + 4, idx[2 * c + 1] = c * kParamsPerCurve + 6;
  return idx;
}();

// What a network predicts per step.
enum class Task {
  kKeyPoses,        // stage 1: per beat -> key pose (168)
  kCurves,          // stage 2: per segment (+ bounding key poses) -> curve parameters (693)
  kCurveToFrames,   // ablation baseline: per 60 fps frame (0.5 s window) -> pose (168)
};

// Attention masks of the paper's Table 3. All of them are relative: no absolute positions.
enum class Attention {
  kGlobal,    // every key (causal in the decoder)
  kLocal,     // keys within the window
  kGaussian,  // keys within the window, additive bias -r^2 / (2 sigma^2)
  kLearned,   // keys within the window, learnable additive bias per relative offset (default)
};

// The decoder variants of the paper's Table 2.
enum class Variant {
  kKpm,     // DanTrans: structured attention (joints = heads) + KPM (FK-IK blocks)
  kLinear,  // "KPM -> Linear": standard multi-head attention + feed-forward over d_model
  kGnn,     // "KPM -> GNN": structured attention + 2 graph-convolution layers (skeleton adjacency)
};

// What a model file holds (its config's "kind").
enum class ModelKind {
  kDanceformer,    // "danceformer": stage 1 (key poses per beat) + stage 2 (curves per segment)
  kCurveToFrames,  // "curve_to_frames": the ablation baseline, one network, a pose per frame
};

std::string to_string(ModelKind k);
std::string to_string(Task t);
std::string to_string(Attention a);
std::string to_string(Variant v);
// Parse the names to_string writes ("danceformer", "key_poses", "learned", "kpm", ...); throw
// model_error.
ModelKind model_kind_from_string(const std::string& s);
Task task_from_string(const std::string& s);
Attention attention_from_string(const std::string& s);
Variant variant_from_string(const std::string& s);

struct NetConfig {
  Task task = Task::kKeyPoses;
  int input_dim = audio::kStepFeatureDim;  // 53 (52 for kCurveToFrames)
  int d_model = 128;                       // encoder width d
  int enc_heads = 4;                       // encoder attention heads (d_model % enc_heads == 0)
  int enc_ff = 256;                        // encoder feed-forward width
  int n_enc = 2;                           // encoder layers
  int joint_features = 32;                 // F: decoder features per joint (paper 64)
  int n_dec = 2;                           // decoder layers (paper 6)
  int kpm_blocks = 2;                      // FK-IK blocks per decoder KPM (paper 2)
  int lin_heads = 4;                       // heads of the kLinear variant (d_model % lin_heads == 0)
  int lin_ff = 256;                        // feed-forward width of the kLinear variant
  int noise_dim = 8;                       // z, drawn once per dance from N(0, I)
  Attention attention = Attention::kLearned;
  int window = 17;                         // odd; encoder / cross: |r| <= (window-1)/2; decoder: -(window-1) <= r <= 0
  double gaussian_sigma = 4.0;             // steps, for kGaussian
  Variant variant = Variant::kKpm;
  double dropout = 0.1;                    // training only
  int disc_hidden = 128;                   // discriminator MLP width
  // The decoder's step input holds the previous step's output (autoregressive, the paper's
  // DanTrans). false: it holds zeros (the noise and, for kCurves, the bounding key poses
  // still enter), so generation equals the training forward pass and no exposure bias can
  // accumulate (docs/TRAINING.md "Recipe").
  bool feedback = true;

  // Output values per step: 168 (key poses, frames) or 693 (curves).
  int output_dim() const;
  // Decoder input values per joint before the noise: 7 (previous key pose) or
  // 28 + 21 + 7 + 7 = 63 (previous segment's curve parameters, padded to the root's 49, and
  // the two bounding key poses).
  int decoder_input_per_joint() const;
  // Steps of context on each side that one encoder layer / the cross-attention sees;
  // -1 for global attention (unbounded).
  int half_window() const;
  // Throws df::model_error("<what>: <field> ...") when a field is out of range.
  void validate(const std::string& what = "model config") const;
};

// Per-dimension feature statistics, applied as (x - mean) / std before the encoder
// (docs/DESIGN.md §3 "Feature normalisation"). Empty vectors mean "identity".
struct FeatureStats {
  std::vector<float> mean;
  std::vector<float> std;
  // Throws model_error unless both are empty or both have `dim` finite entries with std > 0.
  void validate(int dim, const std::string& what) const;
};

// How a key-pose vector (formats.h) holds the root rotation and the joint positions.
// kWorld: the root's local rotation as a quaternion and joint positions minus the pelvis in
// world axes (model files without the field). kHeading: the root rotation split into its
// heading (twist about the vertical, as sin / cos of the angle) and the heading-free tilt
// (swing), and joint positions in the root's heading frame, so that nothing the network
// regresses depends on which way the dancer happens to face (docs/MODEL.md "Key-pose frame").
enum class KeyPoseFrame { kWorld, kHeading };

// Which of the two signs of each joint's rotation quaternion (q and -q are the same rotation) a
// key-pose vector holds (docs/MODEL.md "Rotation signs"). kAsGiven: the pose's own (the motion's
// signs, consecutive along time from an arbitrary first frame: model files without the field).
// kHemisphere: w >= 0 for every joint, so that one rotation always has one target; a network
// regressing both signs of one rotation learns their average, a rotation no dancer made.
enum class RotationSigns { kAsGiven, kHemisphere };

// Which music the input features are standardised over before the train split's statistics
// (stats1 / stats2) apply (docs/MODEL.md "Song-scoped features"). kDataset: none, the raw
// features (model files without the field). kSong: every feature but the beat interval / segment
// duration is first standardised to mean 0, std 1 over the song's own steps
// (model::standardise_over_song), so that a loud, compressed rock song and a quiet waltz present
// their changes on the same scale: the network responds to what changes within the song, the
// tempo stays absolute.
enum class FeatureScope { kDataset, kSong };

// What stage 2's inner-knot offsets d1, d2 are measured from (docs/MODEL.md "Curve offsets").
// kLine: the straight line between the segment's keys, as the curves hold them (model files
// without the field). kSpline: the natural cubic spline through the key poses
// (curves/spline_offsets.h), so that a neutral prediction follows a smooth path through the keys.
enum class CurveOffsetBase { kLine, kSpline };

// The calibration of stage 1's motion amplitude (docs/MODEL.md "Energy calibration";
// pipeline/energy.h): a regression network trained by L2 predicts the conditional mean and moves
// less than the dancers do. Fitted by `danceformer calibrate` on the train split's pairs:
// log(dancer key speed) = log_scale + exponent * log(generated key speed), least squares over the
// pairs, and within a song the same for the local key speed around each key relative to the
// song's (local_exponent); generation scales the key poses' beat-to-beat motion so that the dance
// moves at the fits' predictions, each key's gain held to [1 / max_gain, max_gain].
// Stage 2 regresses its inner-knot offsets d1, d2 towards their mean in the same way:
// offset_gain scales every predicted offset's deviation from the train labels' mean before the
// offsets are held to the labels' range (generator.h); `calibrate --offset-gain` sets it (0: the
// ratio of the labels' mean |d - mean| to the predictions', in the labels' std units, stage 2 on
// the dancers' own key poses; default 1, and 1 in the shipped model: docs/MODEL.md).
// coarse_offset_gain does the same for the segments of a coarser key grid (`generate` keys a
// fast song on every k-th beat, k > 1: generator.h key_every), fitted by `calibrate` so that the
// train pairs keyed that way move as their dancers. coarse_pulse_depth is the beat pulse
// (curves/tcb.h BeatPulse) `generate` plays such a dance on, the pulse beats the music's: on a
// coarse grid the curves pass the beats between keys at full speed and the keys themselves lose
// their stop, and the pulse gives the dance back the beat that an every-beat dance has from its
// keys; fitted by `calibrate` so that the train pairs keyed that way are as far above chance in
// beat consistency as the train pairs keyed on every beat (docs/MODEL.md "Coarse beat pulse").
// Absent (pairs == 0): off.
inline constexpr double kMinOffsetGain = 0.25, kMaxOffsetGain = 4;
struct EnergyCalibration {
  double log_scale = 0;
  double exponent = 1;
  double local_exponent = 1;  // 1: the song's shape of energy over time is kept
  double max_gain = 2;
  double offset_gain = 1;  // 1: stage 2's offsets as predicted (files without the field)
  double coarse_offset_gain = 1;  // the same on segments spanning k > 1 beats (files without it: 1)
  // The gain for segments of every key_every-th beat (1 when the calibration is off).
  double offset_gain_for(int key_every) const {
    return !enabled() ? 1 : key_every > 1 ? coarse_offset_gain : offset_gain;
  }
  double coarse_pulse_depth = 0;  // [0, curves::kMaxPulseDepth]; 0: none (files without it)
  // The pulse depth for keys on every key_every-th beat (0 on every beat or without calibration).
  double pulse_depth_for(int key_every) const { return enabled() && key_every > 1 ? coarse_pulse_depth : 0; }
  int pairs = 0;          // pairs of the fit; 0 = no calibration
  std::string split;      // the split it was fitted on
  bool enabled() const { return pairs > 0; }
  void validate(const std::string& what) const;
};

// A whole model: two stages (ModelKind::kDanceformer) or one network (kCurveToFrames).
struct ModelConfig {
  ModelKind kind = ModelKind::kDanceformer;
  KeyPoseFrame key_pose_frame = KeyPoseFrame::kWorld;  // of stage 1's outputs and stage 2's input
  RotationSigns rotation_signs = RotationSigns::kAsGiven;  // of the same key-pose vectors (and the frames of Curve-to-Frames)
  FeatureScope feature_scope = FeatureScope::kDataset;  // of both stages' (or Curve-to-Frames') input features
  NetConfig stage1;          // kKeyPoses (or kCurveToFrames for ModelKind::kCurveToFrames)
  NetConfig stage2;          // kCurves (unused for kCurveToFrames)
  CurveOffsetBase curve_offsets = CurveOffsetBase::kLine;  // of stage 2's outputs and inputs
  EnergyCalibration energy;  // of stage 1's key poses (two-stage models only)
  FeatureStats stats1;       // stage 1 input statistics
  FeatureStats stats2;       // stage 2 input statistics
  // Output statistics (docs/DESIGN.md §5 "Target normalisation"): per-dimension mean / std of the
  // train split's stage 1 targets (168 key-pose values; frames for curve_to_frames) and stage 2
  // targets (693 curve parameters). When set, a network predicts and is fed (y - mean) / std,
  // stage 2's key-pose conditioning included, and the generator maps its outputs back. Empty
  // vectors mean raw values (model files written before they existed).
  FeatureStats targets1;
  FeatureStats targets2;
  std::string notes;         // free text (training run, data), kept in the file

  bool has_stage2() const { return kind == ModelKind::kDanceformer; }
  void validate(const std::string& what = "model config") const;
};

// Sizes: "default" (d 128, F 32, N_enc 2, N_dec 2: trainable in hours on 2 CPU cores),
// "paper" (d 256, F 64, N_enc 2, N_dec 6), "tiny" (tests), "micro" (d 4, F 2: fuzz seeds).
// Throws usage_error otherwise.
NetConfig default_net_config(Task task, const std::string& size = "default");
ModelConfig default_model_config(const std::string& size = "default");

std::string to_json_text(const NetConfig& c);
std::string to_json_text(const ModelConfig& c);
// Parse what to_json_text wrote; missing fields keep their defaults, unknown fields and bad
// values throw model_error naming `what` and the field.
NetConfig net_config_from_json_text(const std::string& text, const std::string& what);
ModelConfig model_config_from_json_text(const std::string& text, const std::string& what);

}  // namespace df::model

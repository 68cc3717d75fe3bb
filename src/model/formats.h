// The networks' value formats, Torch-free (the trainer, the generator and the data stage share
// them): key-pose vectors (stage 1 output, stage 2 conditioning), curve-parameter vectors
// (stage 2 output) and the Curve-to-Frames baseline's input windows.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "audio/features.h"
#include "curves/tcb.h"
#include "model/config.h"
#include "motion/clip.h"

namespace df::model {

using KeyPoseVector = std::array<float, kKeyPoseDim>;      // 24 x (3 position + 4 quaternion)
using CurveParamVector = std::array<float, kCurveParamDim>;  // 99 curves x 7 parameters
using FrameFeatures = std::array<float, audio::kFrameFeatureDim>;

// Pose -> key-pose vector: joint j's 7 values at [7 j, 7 j + 7): position (root: the root
// translation in metres; other joints: world position minus the pelvis position, metres, from
// forward kinematics on smpl_skeleton()), then the local rotation x, y, z, w.
// KeyPoseFrame::kHeading changes two things (config.h): the root's 4 rotation values are
// (swing x, sin heading, swing z, cos heading) for the root rotation q = twist_y(heading) swing,
// the swing having no y part (swing-twist decomposition about the vertical; ref: Dobrowolski
// 2015, "Swing-twist decomposition in Clifford algebra"), which is the same for q and -q; and
// the other joints' positions are rotated by -heading (the root's heading frame).
// RotationSigns::kHemisphere (config.h) gives every joint's quaternion with w >= 0 (the heading
// frame's root values are sign-free already).
KeyPoseVector encode_key_pose(const motion::Pose& pose, KeyPoseFrame frame, RotationSigns signs);
// Key-pose vector -> Pose: the root translation and the 24 local rotations, each normalised
// (a zero or non-finite quaternion becomes the identity; kHeading: a zero heading pair is
// heading 0, a swing whose |(x, z)| exceeds 1 is normalised). Joint positions are not used.
motion::Pose decode_key_pose(const KeyPoseVector& v, KeyPoseFrame frame);

// One segment's curve parameters <-> the network's vector: curve k's tension, continuity, bias,
// u1, d1, u2, d2 at [7 k, 7 k + 7) (config.h layout). decode(encode(p)) == p up to float rounding.
using SegmentParams = std::array<curves::TcbParams, kNumCurves>;
CurveParamVector encode_curve_params(const SegmentParams& segment);
SegmentParams decode_curve_params(const CurveParamVector& v);

// FeatureScope::kSong (config.h): each of the first `standardised_dims` of the n steps' `dim`
// values (row-major, in place) minus its mean over the steps, divided by its standard deviation
// over them, floored at 1e-3 of its mean magnitude + 1e-6 (a value constant over the song becomes
// 0, not noise blown up). The song-level form of cepstral mean and variance normalisation (ref:
// Viikki & Laurila 1998, "Cepstral domain segmental feature vector normalization for noise robust
// speech recognition"). Step vectors keep their last value (the beat interval / segment
// duration, seconds) absolute: kSongStandardisedStepDims.
inline constexpr int kSongStandardisedStepDims = audio::kFrameFeatureDim;
void standardise_over_song(float* x, std::int64_t n, int dim, int standardised_dims);
// The standard deviation a feature is divided by, here and in the train split's statistics
// (FeatureStats): sqrt(variance), floored at 1e-3 of the mean magnitude + 1e-6.
double floored_feature_std(double variance, double mean_magnitude);

// The seed of stage 2's noise for a dance of seed `seed` (stage 1 draws from `seed` itself), so
// that the two stages' noise differ. The generator and the trainer's evaluation both use it.
inline constexpr std::uint64_t stage2_seed(std::uint64_t seed) { return seed ^ 0xD1B54A32D192ED03ull; }

// Makes network output usable as curve parameters (docs/DESIGN.md §4): tension, continuity, bias
// clamped to [-1, 1]; u1, u2 clamped to [kMinU, 1 - kMinU] and ordered with u2 - u1 >= kMinU;
// non-finite values replaced by the neutral value (0; u1 = 1/3, u2 = 2/3).
inline constexpr float kMinU = 0.05f;
void sanitize_curve_params(CurveParamVector& p);

// Noise z for a dance: dim values from N(0, 1), portable across platforms and Torch versions
// (splitmix64 + Box-Muller on the seed). ref: Steele, Lea, Flood 2014; Box & Muller 1958.
std::vector<float> noise_values(std::uint64_t seed, int dim);

// The "KPM -> GNN" variant's graph: the symmetric-normalised skeleton adjacency with self
// loops, D^-1/2 (A + I) D^-1/2, A = the undirected bones of smpl_skeleton(); [24 x 24] row-major.
// ref: Kipf & Welling 2017 eq. 2.
std::vector<float> skeleton_adjacency();

// Input of the Curve-to-Frames baseline (paper "Effectiveness of Curve Prediction"): for each
// output frame k at time k / out_fps, the Hamming-weighted mean of the framewise features
// whose frame centres (i / frame_rate_hz) lie within the window_s window centred on it
// (the frame nearest to it when none does). Frames before 0 or after the end are absent from
// the mean. num_frames = floor(duration_s * out_fps) + 1. Throws input_error on bad arguments.
// ref: docs/DESIGN.md §3 (stage 1's Hamming-weighted window, here 0.5 s at a 1/60 s step).
// The same windows centred on start_s + k / out_fps for k = 0 .. num_frames - 1 (no argument
// checks: framewise non-empty, rates and window positive). The trainer's crops use it.
std::vector<FrameFeatures> windowed_frame_features(const std::vector<FrameFeatures>& framewise,
                                                   double frame_rate_hz, double start_s, std::int64_t num_frames,
                                                   double out_fps, double window_s);
std::vector<FrameFeatures> curve_to_frames_features(const std::vector<FrameFeatures>& framewise,
                                                    double frame_rate_hz, double duration_s,
                                                    double out_fps = 60.0, double window_s = 0.5);

}  // namespace df::model

// The Curve-to-Frames baseline's data for a prepared pair (paper "Effectiveness of Curve
// Prediction"; model::Task::kCurveToFrames): per 60 fps frame, the 0.5 s Hamming-weighted window
// of the framewise music features (model::curve_to_frames_features' definition) and the
// ground-truth pose. The prepared dataset holds per-beat / per-segment features only, so the
// framewise features are recomputed from the pair's song (PairRecord::audio_path, decoded and
// analysed as `generate` does: audio::load_audio + audio::analyze_frames). Torch-free.
//
//   auto frames = df::data::pair_frame_data(pair, 60.0);   // frames.features[k] at pair time k / 60
//
// Times are pair time (0 = the motion's first frame; song time = motion_start_s + pair time).
#pragma once

#include <cstdint>
#include <vector>

#include "data/dataset.h"
#include "model/formats.h"
#include "motion/clip.h"

namespace df::data {

// model::curve_to_frames_features with the output frames shifted: frame k is centred on song
// time start_s + k / out_fps (k = 0 .. num_frames - 1). With start_s = 0 and num_frames =
// floor(duration * out_fps) + 1 it equals model::curve_to_frames_features. Frames of the window
// outside the song are absent from the mean (the nearest frame is used when none is inside).
// Throws input_error on bad arguments.
std::vector<model::FrameFeatures> shifted_frame_features(const std::vector<model::FrameFeatures>& framewise,
                                                         double frame_rate_hz, double start_s,
                                                         std::int64_t num_frames, double out_fps = 60.0,
                                                         double window_s = 0.5);

// Frames at k / fps covering the pair's dense motion: floor(motion duration * fps) + 1.
std::int64_t pair_frame_count(const data::PairRecord& pair, double fps = 60.0);

struct PairFrames {
  std::vector<model::FrameFeatures> features;  // per frame, raw (not normalised)
  std::vector<motion::Pose> poses;             // the dense motion sampled at k / fps
};
// Loads and analyses the pair's song. Throws input_error naming the audio file when it is
// missing or unreadable, or when the motion is empty.
PairFrames pair_frame_data(const data::PairRecord& pair, double fps = 60.0);

}  // namespace df::data

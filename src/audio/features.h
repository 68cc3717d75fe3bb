// The music features the networks read (DESIGN.md §3): 52-d framewise features (13 MFCC +
// delta + delta-delta + log energy + 12 chroma), a 53-d vector per beat (Hamming-weighted
// 0.8 s window + beat interval) and a 53-d vector per inter-beat segment (mean + duration).
#pragma once

#include <array>
#include <vector>

#include "audio/audio.h"

namespace df::audio {

inline constexpr int kFrameFeatureDim = 52;
inline constexpr int kStepFeatureDim = 53;
using StepFeatures = std::array<float, kStepFeatureDim>;

struct MusicFeatures {
  double duration_s = 0;
  std::vector<double> beat_times_s;          // N beats
  std::vector<StepFeatures> per_beat;        // N vectors (stage 1 input)
  std::vector<StepFeatures> per_segment;     // N - 1 vectors (stage 2 input)
};

// Requires at least two beats inside the audio; throws df::input_error otherwise.
MusicFeatures extract_features(const Audio& audio, const std::vector<double>& beat_times_s);

}  // namespace df::audio

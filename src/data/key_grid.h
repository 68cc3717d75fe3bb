// A prepared pair on a coarser key grid: the keys on every k-th of its beats, as `generate` keys
// a fast song (pipeline/key_times.h key_grid). What the trainer's key grids learn from
// (TrainOptions::key_grids) and what `calibrate` fits stage 2's coarse offset gain and the coarse
// beat pulse on (model::EnergyCalibration::coarse_offset_gain, coarse_pulse_depth). Torch-free.
//
//   const auto beats = df::data::key_grid_beats(pair.beat_times_s.size(), 2, 0);  // 0, 2, 4, ...
//   const df::data::KeyGridPair g = df::data::key_grid_pair(pair, beats, true);
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "audio/features.h"
#include "curves/tcb.h"
#include "data/dataset.h"
#include "motion/clip.h"

namespace df::data {

// The beats phase, phase + k, ... of num_beats (k >= 1, phase >= 0).
std::vector<std::size_t> key_grid_beats(std::size_t num_beats, int k, int phase);

struct KeyGridPair {
  std::vector<double> times_s;                   // the grid's beats, pair time
  std::vector<motion::Pose> key_poses;           // the dance there (the pair's key poses)
  // Per key, the pair's per-beat vector with its interval the time to the next key
  // (audio::beat_interval_s on the grid), as features_from_frames computes it on the grid.
  std::vector<audio::StepFeatures> per_beat;
  // Per segment, audio::merged_segment of the pair's segments inside it.
  std::vector<audio::StepFeatures> per_segment;
  // With fit_labels: curves fitted to the dance at the grid's keys (curves::fit_curves with
  // prepare's options, line-relative offsets), one per segment; else empty.
  std::vector<std::array<curves::TcbParams, curves::kNumCurves>> segments;
};
// `beats`: increasing indices into the pair's beats, at least 2 (internal_error otherwise).
KeyGridPair key_grid_pair(const PairRecord& r, const std::vector<std::size_t>& beats, bool fit_labels);

}  // namespace df::data

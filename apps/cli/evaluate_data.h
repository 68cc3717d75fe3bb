// The held-out-split mode of `danceformer evaluate` (implemented in evaluate_data.cpp, called
// by cmd_evaluate.cpp; the models run on the Torch-free runtime, model/generator.h).
//
// For every pair of the prepared dataset's `split`, every model generates a dance from the
// pair's music with the same seed, exactly as `generate` makes one, but from the prepared inputs:
//   kind "danceformer": stage 1 on the pair's per-beat features (key poses, grounded as
//     `generate` grounds them), stage 2 on its per-segment features, the TCB curves through the
//     pair's beats, grounded on the dense motion as `generate` grounds them (the pipeline's
//     two_stage_curves, src/pipeline/steps.h), then sampled at 60 fps and cleaned as `generate`
//     cleans it (steps.h dance_motion: knee limits, grounding, foot locking; docs/CLEANUP.md);
//   kind "curve_to_frames": the 0.5 s per-frame music windows recomputed from the pair's song
//     (data/frame_data.h), 60 fps poses (grounded and cleaned the same way).
// Every clip, the ground truth's included, is then sampled at the pair's own frame rate (the
// dataset's fps) at the times first beat + k / fps up to the last beat: the span the curves
// cover. The music beats are the pair's beats, in seconds from that first beat.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "data/dataset.h"
#include "eval/motion_metrics.h"
#include "model/generator.h"
#include "motion/clip.h"

namespace df::cli {

struct DataEvaluationInput {
  std::filesystem::path data;  // prepared dataset (danceformer prepare)
  std::string split = "val";
  // (row name, model file), in table order.
  std::vector<std::pair<std::string, std::filesystem::path>> models;
  std::uint64_t seed = 1;
};

struct DataEvaluation {
  std::vector<eval::EvalClip> reference;    // named by pair
  std::vector<eval::SystemClips> systems;   // one per model, clips paired with `reference`
};

// Throws input_error (dataset, split with no pair, a song that cannot be read), model_error
// (a model file), usage_error (a bad row name).
DataEvaluation generate_for_split(const DataEvaluationInput& in);

// One pair's clips as generate_for_split makes them, on the pair's window (first beat to last
// beat at the pair's fps): the dancer's, and a two-stage model's dance (kind "danceformer").
// `danceformer calibrate` measures the same dances. Throws input_error for a pair without beats
// or motion.
motion::MotionClip reference_pair_clip(const data::PairRecord& p);
motion::MotionClip danceformer_pair_clip(const model::Generator& gen, const data::PairRecord& p, std::uint64_t seed);

// The pair keyed on every `every`-th of its beats from its first, as `generate` keys a song above
// --max-key-bpm (pipeline/key_times.h key_grid): stage 1 on the grid's per-beat vectors, stage 2
// on its merged segments with key_every = `every` (data/key_grid.h key_grid_pair), the rest as
// danceformer_pair_clip; and the dancer; both on the window from the first to the grid's last
// key. Unlike `generate`, the grid starts at the pair's first beat (the dance's, not the song's)
// and gets no keys added to cover the song. `danceformer calibrate` fits the coarse grids' offset
// gain on these. every >= 2, and the grid needs 2 keys (input_error otherwise).
motion::MotionClip reference_grid_pair_clip(const data::PairRecord& p, int every);
motion::MotionClip danceformer_grid_pair_clip(const model::Generator& gen, const data::PairRecord& p, int every,
                                              std::uint64_t seed);

}  // namespace df::cli

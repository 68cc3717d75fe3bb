// The DanceFormer trainer (docs/DESIGN.md §5 "Loss", §8 "Training at scale").
//
//   df::train::TrainOptions o;
//   o.data = "dwm.dfdata"; o.out_dir = "run"; o.steps = 3000;
//   df::train::TrainResult r = df::train::train(o);   // run/model.dfm, run/train.log, checkpoints
//
// What one step does (both stages unless `stage` says otherwise), on a global batch of
// `batch` random crops of `crop` beats from the train split:
//   stage 1: features = per-beat features [B, T, 53], targets = key poses [B, T, 168];
//   stage 2: features = per-segment features [B, T, 53], targets = fitted TCB curve parameters
//            [B, T, 693], conditioned on the T + 1 ground-truth key poses bounding the segments.
//   Teacher forcing: the decoder sees the right-shifted ground truth. z: per crop, from the crop
//   sampler (noise_for_seed), so it does not depend on the process layout.
//   Discriminator step: softplus(-D(real)) + softplus(D(fake)), fake detached.
//   Generator step: L2 (mean squared error) + lambda_adv x softplus(-D(fake)) (the
//   non-saturating GAN loss). ref: paper "Training Objective"; Goodfellow et al. 2014 §3.
//   Adam betas (0.5, 0.999), lr 2e-4, x0.1 at steps/3 and 2 steps/3. ref: paper
//   "Implementation Details" (100k / 200k of 300k steps, scaled to the run).
//
// Checkpoints (<out>/ckpt-<step>.dfckpt, the last two kept; layout in checkpoint.h) hold the
// config, feature statistics, weights and buffers, both Adam states, the step, the crop
// sampler's state and the torch generator's state; `resume` continues from the newest one that
// verifies, bit-identically on the same process layout and thread count.
//
// Data parallel: RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT (as torchrun sets them) select
// c10d over Gloo; every rank draws the same global batch from the shared sampler and trains on
// its own contiguous slice (batch must divide by the world size); gradients are averaged in
// ~25 MB flattened buckets (one allreduce each); BatchNorm running statistics are averaged over
// the ranks after every step (batch statistics stay per rank, as with DDP without SyncBatchNorm);
// parameters are broadcast from rank 0 at the start; rank 0 writes logs, checkpoints and the model.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "model/config.h"
#include "model/formats.h"

namespace df::train {

// Which stages' losses a run trains (--stage 1, 2 or both).
enum class Stages { kFirst, kSecond, kBoth };
std::string to_string(Stages s);  // "1", "2", "both"
// Throws usage_error for anything but what to_string writes.
Stages stages_from_string(const std::string& s);

struct TrainOptions {
  std::filesystem::path data;         // prepared dataset (danceformer prepare)
  std::filesystem::path config_file;  // optional ModelConfig JSON (model/config.h); else size etc.
  std::filesystem::path out_dir = "train-out";
  std::string size = "default";       // tiny | default | paper (without config_file)
  std::string variant = "kpm";        // kpm | linear | gnn | curve_to_frames (the baseline, see train())
  std::string attention = "learned";  // global | local | gaussian | learned
  Stages stage = Stages::kBoth;       // which losses are trained
  std::int64_t steps = 0;             // total steps (lr schedule scales to it); 0: 3000, or the checkpoint's
  std::int64_t until = -1;            // stop after this step (a chunk of the run), -1: steps
  bool resume = false;
  std::uint64_t seed = 1;
  int batch = 8;                      // global batch (crops per step, all ranks together)
  int crop = 32;                      // beats per crop (stage 2: segments)
  double lr = 2e-4;
  double lambda_adv = 0.01;
  int checkpoint_every = 200;
  int val_every = 500;                // 0: only at the end
  int log_every = 10;
  int threads = 0;                    // intra-op threads; 0: hardware threads / local ranks
  int throttle_ms = 0;                // test aid: sleep per step (makes kill timing reliable)
  bool free_running_val = true;       // also generate the val songs autoregressively
  // The recipe (docs/TRAINING.md "Recipe"). Targets normalised per dimension with the train
  // split's statistics (stored in the model: config.h targets1 / targets2).
  bool normalize_targets = true;
  // Every train pair also enters mirrored (motion::mirrored key poses, curves::mirrored
  // parameters, the same music): twice the dances.
  bool mirror = true;
  // Scheduled sampling of stage 1 (and of Curve-to-Frames), parallel form: `sampled_passes`
  // gradient-free teacher-forced passes, each feeding its predictions back as the decoder input
  // of the next at a random `p` of the steps, before the pass that is trained; p ramps linearly
  // from 0 at step 0 to `sampled_max` at half the run. 0 passes: teacher forcing only.
  // ref: Bengio et al. 2015 "Scheduled sampling"; Duckworth et al. 2019 "Parallel scheduled sampling".
  int sampled_passes = 2;
  double sampled_max = 0.75;
  // Weight of stage 1's motion loss (Curve-to-Frames too): per crop and output dimension, the
  // mean size of the predicted step change |y^_t - h_{t-1}| (h: the decoder's input history)
  // against the data's |y_t - y_{t-1}|, squared difference relative to the batch's mean change of
  // that dimension (+ 0.01), in normalised units. L2 alone
  // shrinks every predicted change towards the conditional mean (the next beat's direction is
  // uncertain), so a generated dance creeps towards a statue; this term keeps its size.
  double lambda_motion = 1.0;
  // Weight of stage 2's offset loss: per crop and inner-knot offset (d1, d2 of every curve), the
  // mean size of the predicted offset |y^| against the labels' |y| (normalised units: the
  // deviation from the train labels' mean), squared difference relative to the batch's mean size
  // of that offset (+ 0.1). L2 alone predicts the conditional mean, which for the part of a
  // path between keys that the music does not fix is the spline itself: a segment without a
  // dancer's swing. Needs normalised targets. 0: off.
  double lambda_offsets = 0.0;
  // The offset loss on the segments of the coarser key grids only (key_grids > 1): the spans of
  // two beats and more, where the inner beats' motion leaves the spline through the keys.
  bool offsets_coarse_only = false;
  // Stage 1's (and Curve-to-Frames') decoder feedback (config.h NetConfig::feedback) for a fresh
  // run without --config.
  bool stage1_feedback = true;
  // Key poses in the root's heading frame (config.h KeyPoseFrame::kHeading) for a fresh run
  // without --config; false: the world frame (`--world-key-poses`).
  bool heading_key_poses = true;
  // Stage 2's offsets d1, d2 from the natural cubic spline through the keys (config.h
  // CurveOffsetBase::kSpline) for a fresh run without --config; false: from the straight line
  // (`--line-offsets`).
  bool spline_offsets = true;
  // Both stages' input features standardised over each song before the train split's statistics
  // (config.h FeatureScope::kSong) for a fresh run without --config; false: the raw features
  // (`--dataset-features`).
  bool song_features = true;
  // Also learn from the key grids `generate` uses for fast songs (pipeline/key_times.h: a key on
  // every k-th beat): for k = 2 .. key_grids, every train pair (and its mirror) once per phase,
  // its key poses and per-beat vectors at every k-th beat, the interval to the next key; when
  // stage 2 trains, also the grid's segments (audio::merged_segment) with curves fitted to the
  // dance at the grid's keys as labels. 1: every beat only.
  int key_grids = 1;
  // Keep the FK-IK blocks' BatchNorm layers in eval mode throughout (running statistics at their
  // initial 0 / 1: an affine layer). Batch statistics in training normalise differently from the
  // running statistics generation uses, and the generated dance then moves far less than the
  // trained one (measured: 2-3x too much step change in training, 20x too little generated).
  bool freeze_batchnorm = true;
  double dropout = -1;  // the networks' dropout for a fresh run without --config; < 0: the size's default
  std::filesystem::path dump_params;  // test aid: every rank writes <this>.rank<r> (model bytes)
  // Receives every log line (rank 0), e.g. to print progress on stderr; the library never prints.
  std::function<void(const std::string&)> progress;

  // Throws usage_error naming the option (as the command line spells it) for a value outside its
  // range: --steps >= 0, --until >= -1, --batch >= 1, --crop >= 2, --lr >= 0, --lambda-adv and
  // --lambda-motion >= 0, --log-every >= 1, --checkpoint-every and --val-every >= 0,
  // --threads >= 0, scheduled sampling passes >= 0 and p in [0, 1], --dropout < 1.
  void validate() const;
};

// L2 in the targets' own units (metres / quaternion components / curve parameters), whatever
// the normalisation the networks train in.
struct ValLosses {
  double l2_stage1 = 0, l2_stage2 = 0;          // teacher-forced
  double free_l2_stage1 = -1, free_l2_stage2 = -1;  // autoregressive generation, -1: not run
  std::int64_t steps1 = 0, steps2 = 0;          // val steps the means are over
  // Stage 1 free running: mean displacement of the joints (pelvis-relative, metres) between
  // consecutive generated key poses, and the same on the val data; -1: not run.
  double free_beat_disp_m = -1, data_beat_disp_m = -1;
};

struct Baselines {
  ValLosses mean_pose;  // predict the train split's mean target everywhere
  ValLosses nearest;    // the train crop nearest in (normalised) music features
};

struct TrainResult {
  std::int64_t start_step = 0, end_step = 0;
  double steps_per_s = 0;           // measured over this invocation's steps
  double samples_per_s = 0;         // global crops per second
  std::vector<std::pair<std::int64_t, ValLosses>> val;  // this invocation's validations
  Baselines baselines;
  std::filesystem::path model_file;  // written at end_step == steps (rank 0), else empty
  std::string resumed_from;          // checkpoint file used, "" for a fresh run
};

// Scheduled sampling's probability at a step: sampled_max x min(1, 2 step / steps); 0 without passes.
double sampled_probability(const TrainOptions& o, std::int64_t step, std::int64_t steps);

// The step's learning rate: lr x 0.1^floor(3 step / steps), at most two drops.
double learning_rate(double base_lr, std::int64_t step, std::int64_t steps);

// Per-dimension mean / std of the train split's per-beat and per-segment features (std floored
// at 1e-3 of the mean |x| + 1e-6 to keep constant dimensions finite). Throws input_error when
// the split has no pairs.
void compute_feature_stats(const data::Dataset& ds, model::FeatureStats& stats1,
                           model::FeatureStats& stats2);

// The same statistics over per-frame windows (Curve-to-Frames, 52-d), from the train pairs'
// frame features (frame_data.h). Throws input_error when the list is empty.
void compute_frame_stats(const std::vector<const std::vector<model::FrameFeatures>*>& train_frames,
                         model::FeatureStats& stats);

// Curve-to-Frames (variant "curve_to_frames", or a config file of kind "curve_to_frames"): one
// network (model::Task::kCurveToFrames, the "linear" decoder) from the 0.5 s per-frame music
// windows to the 60 fps poses, both recomputed per pair from its song and dense motion
// (frame_data.h); crops of `crop` FRAMES; the same losses as stage 1 (L2 on the 168 pose values
// + lambda_adv x the non-saturating adversarial loss, with its own discriminator); stage is "1".
//
// Runs (or resumes) training. Throws usage_error on bad options, input_error on bad data,
// output_error when out_dir cannot be written, model_error on a bad config file.
TrainResult train(const TrainOptions& options);

}  // namespace df::train

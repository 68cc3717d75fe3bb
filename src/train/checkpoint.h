// Training checkpoints (docs/DESIGN.md §8): everything needed to continue a run exactly.
//
// Layout, version 1 (integers little-endian):
//   [0, 8)   magic "DFCKPT\x1a\n"
//   [8, 12)  u32 version = 1
//   then five sections, each u64 length + bytes:
//     1. UTF-8 JSON state: {"step", "options" (the run's TrainOptions), "sampler_state",
//        "val_history"}
//     2. the model (model/model_file.h bytes, discriminators included): config, feature
//        statistics, weights and buffers (BatchNorm running statistics)
//     3. the generator networks' Adam state, 4. the discriminators' Adam state: per parameter
//        in parameter order: u8 present; if present i64 step, then exp_avg and exp_avg_sq as
//        float32 (the parameter's element count each)
//     5. the torch default CPU generator's state bytes
//   last 4   u32 CRC-32 of every byte before it (model::crc32)
// A file that is truncated, has a bad checksum or does not match the config is refused with
// model_error("<file>: <problem>").
#pragma once

#include <torch/optim/adam.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "nn/torch_model.h"

namespace df::train {

struct CheckpointState {
  std::int64_t step = 0;
  std::string options_json;     // TrainOptions as JSON (trainer.cpp)
  std::uint64_t sampler_state = 0;
  std::string val_history_json = "[]";
};

// Serialises; the optimisers must hold exactly the model's parameters in the trainer's order.
std::vector<std::uint8_t> checkpoint_to_bytes(const CheckpointState& s, const nn::Model& m,
                                              const torch::optim::Adam& opt_g,
                                              const torch::optim::Adam& opt_d);
// Writes atomically (temp + rename).
void save_checkpoint(const std::filesystem::path& path, const CheckpointState& s,
                     const nn::Model& m, const torch::optim::Adam& opt_g,
                     const torch::optim::Adam& opt_d);

// Verifies the whole file (magic, version, lengths, CRC) before touching anything.
struct LoadedCheckpoint {
  CheckpointState state;
  nn::Model model;
  std::vector<std::uint8_t> opt_g, opt_d, rng;  // raw sections, applied by apply_optimizer_state
};
LoadedCheckpoint load_checkpoint(const std::filesystem::path& path);

// Installs a section written by checkpoint_to_bytes into `opt` (same parameter layout).
void apply_optimizer_state(torch::optim::Adam& opt, const std::vector<std::uint8_t>& bytes,
                           const std::string& source);
// Installs section 5 into the default CPU generator.
void apply_rng_state(const std::vector<std::uint8_t>& bytes, const std::string& source);

// ckpt-<8-digit step>.dfckpt files in `dir`, newest (highest step) first.
std::vector<std::filesystem::path> list_checkpoints(const std::filesystem::path& dir);
std::filesystem::path checkpoint_path(const std::filesystem::path& dir, std::int64_t step);

}  // namespace df::train

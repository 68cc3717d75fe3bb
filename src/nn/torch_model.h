// The networks of a model file as LibTorch modules (training, tests): create them, and convert
// to and from the Torch-free model file (model/model_file.h, which has the format and every
// check). Inference does not need this: model/generator.h runs on the Torch-free runtime.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "model/config.h"
#include "model/model_file.h"
#include "nn/dantrans.h"

namespace df::nn {

using model::ModelConfig;
using model::ModelFile;

struct Model {
  ModelConfig config;
  DanTrans stage1{nullptr};
  DanTrans stage2{nullptr};         // null for kind "curve_to_frames"
  Discriminator disc1{nullptr};     // optional
  Discriminator disc2{nullptr};     // optional

  // Random-initialised networks for `config` (validated), seeded with torch::manual_seed(seed).
  static Model create(const ModelConfig& config, bool with_discriminators, std::uint64_t seed);
  bool has_discriminators() const { return static_cast<bool>(disc1); }
  // Every parameter and buffer, named "stage1.<path>", "stage2.", "disc1.", "disc2.".
  std::vector<std::pair<std::string, Tensor>> named_tensors() const;
  void eval();
};

// Copies of the weights, in named_tensors() order.
ModelFile to_model_file(const Model& m);
// Networks holding `file`'s weights (validated first), in eval mode. `source` names it in errors.
Model model_from_file(const ModelFile& file, const std::string& source);

std::vector<std::uint8_t> model_to_bytes(const Model& m);
Model model_from_bytes(const std::vector<std::uint8_t>& bytes, const std::string& source);
// Atomic write (temp file + rename); output_error when the file cannot be written.
void save_model_file(const std::filesystem::path& path, const Model& m);
// The networks come back in eval mode.
Model load_model_file(const std::filesystem::path& path);

}  // namespace df::nn

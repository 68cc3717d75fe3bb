// The model file (Torch side): the networks of both stages with their config and feature
// statistics, versioned and checksummed.
//
// Layout, version 1 (all integers little-endian):
//   [0, 8)      magic "DFMODEL\x1a"
//   [8, 12)     u32 version = 1
//   [12, 16)    u32 flags: bit 0 = discriminators present
//   [16, 24)    u64 H = header length in bytes
//   [24, 24+H)  header, UTF-8 JSON: {"config": <ModelConfig, config.h>,
//               "tensors": [{"name": "stage1.enc0.attn.wq.weight", "shape": [..]}, ...]}
//   then        the tensors' float32 values, row-major, in header order
//   last 4      u32 CRC-32 (IEEE 802.3, zlib's crc32) of every byte before it
// A file that is missing, has the wrong magic, another version, a bad header, a wrong size,
// a bad checksum, a bad config, or tensors that do not match the config's networks (name or
// shape, either way) is refused with df::model_error("<file>: <problem>").
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "model/config.h"
#include "model/dantrans.h"

namespace df::model {

inline constexpr std::uint32_t kModelFileVersion = 1;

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

std::vector<std::uint8_t> model_to_bytes(const Model& m);
// `source` names the file in error messages.
Model model_from_bytes(const std::vector<std::uint8_t>& bytes, const std::string& source);

// Atomic write (temp file + rename); output_error when the file cannot be written.
void save_model_file(const std::filesystem::path& path, const Model& m);
// The networks come back in eval mode.
Model load_model_file(const std::filesystem::path& path);

// CRC-32 (IEEE, reflected, polynomial 0xEDB88320). ref: zlib crc32().
std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc = 0);

}  // namespace df::model

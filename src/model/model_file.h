// The model file, Torch-free: the networks of both stages as named float32 tensors with their
// config and feature statistics, versioned and checksummed. The CLI's generator (generator.h)
// and the trainer (nn/torch_model.h, LibTorch) both read and write it through this header.
//
// Layout, version 1 (all integers little-endian):
//   [0, 8)      magic "DFMODEL\x1a"
//   [8, 12)     u32 version = 1
//   [12, 16)    u32 flags: bit 0 = discriminators present
//   [16, 24)    u64 H = header length in bytes
//   [24, 24+H)  header, UTF-8 JSON: {"config": <ModelConfig, config.h>,
//               "tensors": [{"name": "stage1.enc0.attn.wq.weight", "shape": [..]}, ...]},
//               written padded with spaces so that the weights start 64-byte aligned (a mapped
//               file is used in place; readers accept any H)
//   then        the tensors' float32 values, row-major, in header order
//   last 4      u32 CRC-32 (IEEE 802.3, zlib's crc32) of every byte before it
// A file that is missing, has the wrong magic, another version, a bad header, a wrong size,
// a bad checksum, a bad config, or tensors that do not match the config's networks (name or
// shape, either way: the exact list is model_tensor_specs) is refused with
// df::model_error("<file>: <problem>"), before anything the config sizes is allocated.
//
//   df::model::ModelFile f = df::model::read_model_file("models/danceformer-default.dfm");
//   const df::model::NamedTensor* w = f.find("stage1.in_proj.weight");  // shape [128, 53]
//   df::model::ModelView v = df::model::ModelView::open(path);  // mapped, no copy of the weights
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string_view>
#include <string>
#include <vector>

#include "base/crc32.h"
#include "model/config.h"
#include "model/layout.h"

namespace df::model {

inline constexpr std::uint32_t kModelFileVersion = 1;

// Every tensor of one DanTrans network of `cfg` (prefix e.g. "stage1."): layout::tensors of
// layout::net(cfg) (model/layout.h), the set nn/dantrans.h registers (the tests check both ways).
std::vector<TensorSpec> net_tensor_specs(const NetConfig& cfg, const std::string& prefix);
// The discriminator of `cfg` (prefix "disc1." / "disc2.").
std::vector<TensorSpec> discriminator_tensor_specs(const NetConfig& cfg, const std::string& prefix);
// The whole file: stage 1, stage 2 (kind "danceformer"), and the discriminators when asked.
std::vector<TensorSpec> model_tensor_specs(const ModelConfig& cfg, bool with_discriminators);
// Parameters (not buffers) of a list of specs.
std::int64_t parameter_count(const std::vector<TensorSpec>& specs);

struct NamedTensor {
  std::string name;
  std::vector<std::int64_t> shape;
  std::vector<float> values;  // row-major, product of shape entries
};

// One tensor as a view: its values live in the ModelView's storage (a mapped file) or in the
// ModelFile it was made from.
struct TensorView {
  std::string name;
  std::vector<std::int64_t> shape;
  std::span<const float> values;
};

struct ModelFile {
  ModelConfig config;
  bool discriminators = false;
  std::vector<NamedTensor> tensors;
  // nullptr when absent.
  const NamedTensor* find(const std::string& name) const;
  // Throws model_error("<what>: ...") unless config is valid and tensors are exactly
  // model_tensor_specs(config, discriminators) (names and shapes, any order) with finite values.
  void validate(const std::string& what) const;
};

// A validated model whose tensors are views, not copies: of a file mapped read-only (open), of
// bytes in memory (parse: the bytes must outlive the view), or of a ModelFile (of: the file must
// outlive the view). What the inference runtime loads from, so that a model file's weights are
// read once, into the runtime's own layout.
class ModelView {
 public:
  // Maps `path` (the mapping lives as long as the view and its copies); refuses a bad file with
  // model_error("<path>: <problem>") as model_file_from_bytes.
  static ModelView open(const std::filesystem::path& path);
  static ModelView parse(std::span<const std::uint8_t> bytes, const std::string& source);
  static ModelView of(const ModelFile& file, const std::string& source);
  // Views without any check: one network's tensors that are no whole model (the runtime's
  // tests against LibTorch, the bench).
  static ModelView of_unchecked(const ModelFile& file);

  ModelConfig config;
  bool discriminators = false;
  std::vector<TensorView> tensors;  // in file order
  // nullptr when absent.
  const TensorView* find(const std::string& name) const;
  // The values copied into a ModelFile.
  ModelFile to_model_file() const;
  // What holds the views' values (the mapping, or an aligned copy of the weights) for as long
  // as anyone keeps it; empty when the values are another object's (parse of bytes, of).
  std::shared_ptr<const void> storage() const { return storage_; }
  // Whether the values are those of the file's mapping (open; not an aligned copy, not another
  // object's): what release_mapped_pages may be given.
  bool mapped() const { return mapped_; }

 private:
  std::shared_ptr<const void> storage_;  // the mapped file (open), else empty
  bool mapped_ = false;                  // storage_ is the file's mapping
  std::vector<std::pair<std::string_view, std::size_t>> by_name_;  // sorted, for find
  void index();
};

// For values of a mapped view (ModelView::mapped) that the reader has copied and will not read
// again: the whole pages inside them leave the process's memory (read back from the file if they
// are read after all; a read-only private file mapping loses nothing). Advice: failure is
// harmless. Costs about 6 us per page on this project's VMs (6 ms for the shipped model's 4.2 MB
// of derived tensors), so a long job's memory bound calls it, not every load
// (NetRuntime::release_derived).
void release_mapped_pages(std::span<const float> values);

std::vector<std::uint8_t> model_file_to_bytes(const ModelFile& m);
// `source` names the file in error messages. Validates (ModelFile::validate) before returning.
ModelFile model_file_from_bytes(std::span<const std::uint8_t> bytes, const std::string& source);
ModelFile read_model_file(const std::filesystem::path& path);
// Atomic write (temp file + rename); output_error when the file cannot be written.
void write_model_file(const std::filesystem::path& path, const ModelFile& m);

// A random-initialised model of `config` (validated), by the specs' Init rules, drawn from a
// portable generator on `seed` (not LibTorch's: the values differ from nn's Model::create).
ModelFile random_model_file(const ModelConfig& config, bool with_discriminators, std::uint64_t seed);

// The files' checksum (base/crc32.h).
using df::crc32;

}  // namespace df::model

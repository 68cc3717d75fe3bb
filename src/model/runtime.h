// The DanTrans networks' inference, Torch-free (docs/DESIGN.md §5; the same arithmetic as
// nn/dantrans.h in eval mode, checked against it by the runtime_equivalence_test cases of tests/nn/nn_test.cpp).
// This is what `danceformer generate` runs: plain float loops over the weights of a model file,
// no LibTorch, so the CLI starts in milliseconds and one incremental step costs microseconds
// instead of LibTorch's per-operator overhead (docs/MODEL.md "Inference runtime").
//
//   df::model::ModelView file = df::model::ModelView::open(path);
//   df::model::NetRuntime net(file.config.stage1, file, "stage1.");
//   std::vector<float> y = net.generate(x, steps, z.data(), nullptr);  // steps x output_dim
//
// Generation is autoregressive exactly as DanTrans::generate: the encoder runs over the whole
// input (local masks make that O(T x window)), the decoder keeps a self-attention cache of the
// last `window` steps, the cross-attention keys / values are computed per chunk of 64 steps,
// BatchNorm is folded into the FK-IK linears. Memory: O(T x d) for the encoder output.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "model/config.h"
#include "model/model_file.h"

namespace df::model {

class NetRuntime {
 public:
  // The network `cfg` from the tensors "<prefix>..." of `file`: those it uses as stored are read
  // in place from the file's storage, which the runtime keeps (ModelView::storage), or copied
  // where the view has none; those it derives (transposed, folded) are its own. The ModelView
  // object may go away afterwards, but a mapped file must not be changed in place while the
  // runtime lives (replace it by rename, as write_model_file does: a file truncated or
  // rewritten in place under a mapping gives SIGBUS or other weights). A missing tensor throws
  // internal_error.
  NetRuntime(const NetConfig& cfg, const ModelView& file, const std::string& prefix);
  ~NetRuntime();
  NetRuntime(NetRuntime&&) noexcept;
  NetRuntime& operator=(NetRuntime&&) noexcept;

  const NetConfig& config() const;
  // The mapped file's pages of the tensors this runtime derived its own copies of (transposed,
  // folded: 43 % of the shipped model) leave the process's memory (release_mapped_pages): for a
  // job whose peak memory counts more than its start (the 1-hour song, docs/PERFORMANCE.md).
  void release_derived() const;
  // Bytes of weights the runtime holds of its own (derived, or copied from a view without
  // storage); the rest it reads in place from the mapped file.
  std::size_t own_weight_bytes() const;
  // features: steps x input_dim, already normalised; z: noise_dim values; key_poses:
  // (steps + 1) x 168 for Task::kCurves (else ignored). Returns steps x output_dim values.
  std::vector<float> generate(const float* features, std::int64_t steps, const float* z,
                              const float* key_poses) const;

 private:
  struct Impl;
  struct Decoder;  // one generation's decoder state
  std::unique_ptr<Impl> impl_;
};

}  // namespace df::model

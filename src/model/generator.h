// Torch-free generation API (the CLI's `generate` and the trainer's evaluation use it).
//
//   df::model::Generator gen("models/danceformer.dfm");           // throws df::model_error
//   auto keys = gen.generate_key_poses(features.per_beat, seed);  // one Pose per beat
//   auto curves = gen.generate_curve_params(features.per_segment, keys.poses, seed);
//   // curves[i]: 99 curves x 7 TCB parameters for the segment between beat i and i + 1
//
// The inputs are raw features (audio/features.h); the generator normalises them with the
// statistics stored in the model file, and maps the outputs back from the networks' normalised
// target space when the model has target statistics (config.h targets1 / targets2). Generation is autoregressive with incremental state:
// N steps cost O(N x window) time and O(window) decoder state, for any N. The same seed gives
// the same dance (z is drawn from the seed with a portable generator, noise_values; stage 2
// uses stage2_seed(seed), formats.h). The networks run on the Torch-free runtime
// (runtime.h): no LibTorch is loaded. A Generator is immutable after construction; its
// methods may run concurrently.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "audio/features.h"
#include "model/config.h"
#include "model/formats.h"
#include "motion/clip.h"

namespace df::model {

struct ModelFile;

struct KeyPoseResult {
  std::vector<motion::Pose> poses;    // one per beat: root translation + normalised rotations
  std::vector<KeyPoseVector> raw;     // the network's output per beat (168 values)
};

class Generator {
 public:
  explicit Generator(const std::filesystem::path& model_file);
  // A model already in memory (tests, the trainer: nn/torch_model.h to_model_file); validated.
  explicit Generator(const ModelFile& model, std::string source = "<memory>");
  ~Generator();
  Generator(Generator&&) noexcept;
  Generator& operator=(Generator&&) noexcept;

  const ModelConfig& config() const;
  std::int64_t parameter_count(int stage) const;  // stage 1 or 2
  // NetRuntime::release_derived for both stages (a long song's peak memory).
  void release_derived() const;
  // NetRuntime::own_weight_bytes of both stages.
  std::size_t own_weight_bytes() const;

  // Stage 1 (kind "danceformer"): N per-beat features -> N key poses. N = 0 gives nothing;
  // non-finite features throw input_error.
  KeyPoseResult generate_key_poses(const std::vector<audio::StepFeatures>& per_beat,
                                   std::uint64_t seed) const;
  // Stage 2: N - 1 per-segment features and the N key poses -> N - 1 curve-parameter vectors
  // (formats.h layout). Unless `sanitize` is false: the offsets d1 / d2 scaled about the train
  // labels' mean by the energy calibration's offset_gain (coarse_offset_gain when the keys sit
  // on every key_every > 1-th beat) and held to the labels' mean +- 3 std
  // (when the model has targets2), then sanitize_curve_params.
  // Throws input_error when key_poses.size() != per_segment.size() + 1.
  std::vector<CurveParamVector> generate_curve_params(
      const std::vector<audio::StepFeatures>& per_segment,
      const std::vector<motion::Pose>& key_poses, std::uint64_t seed, bool sanitize = true, int key_every = 1) const;
  // Curve-to-Frames baseline (kind "curve_to_frames"): per-frame window features
  // (curve_to_frames_features) -> one pose per frame.
  std::vector<motion::Pose> generate_frames(const std::vector<FrameFeatures>& per_frame,
                                            std::uint64_t seed) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace df::model

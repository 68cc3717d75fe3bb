// The generator on the Torch-free runtime (generator.h, runtime.h).
#include "model/generator.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "base/error.h"
#include "model/model_file.h"
#include "model/runtime.h"

namespace df::model {

struct Generator::Impl {
  ModelConfig config;
  std::string source;
  std::int64_t params1 = 0, params2 = 0;
  std::unique_ptr<NetRuntime> stage1, stage2;

  void init(const ModelView& f) {
    config = f.config;
    params1 = df::model::parameter_count(net_tensor_specs(config.stage1, "stage1."));
    stage1 = std::make_unique<NetRuntime>(config.stage1, f, "stage1.");
    if (config.has_stage2()) {
      params2 = df::model::parameter_count(net_tensor_specs(config.stage2, "stage2."));
      stage2 = std::make_unique<NetRuntime>(config.stage2, f, "stage2.");
    }
  }

  // Raw features -> normalised copies: standardised over the song when the model's features are
  // song-scoped (config.h FeatureScope), then (x - mean) / std per dimension (docs/DESIGN.md §3).
  std::vector<float> features(const float* data, std::int64_t n, int dim, const FeatureStats& st) const {
    std::vector<float> x(data, data + n * dim);
    for (std::int64_t i = 0; i < n * dim; ++i) {
      if (!std::isfinite(x[i]))
        throw input_error(source, ": input feature ", i % dim, " of step ", i / dim, " is not finite");
    }
    if (config.feature_scope == FeatureScope::kSong) standardise_over_song(x.data(), n, dim, kSongStandardisedStepDims);
    if (!st.mean.empty()) {
      for (std::int64_t i = 0; i < n * dim; ++i) x[i] = (x[i] - st.mean[i % dim]) / st.std[i % dim];
    }
    return x;
  }
};

namespace {
// The networks' outputs in data units: y * std + mean per dimension (config.h targets1/2;
// identity for empty statistics).
void denormalise(float* y, std::int64_t n, int dim, const FeatureStats& st) {
  if (st.mean.empty()) return;
  for (std::int64_t i = 0; i < n * dim; ++i) y[i] = y[i] * st.std[i % dim] + st.mean[i % dim];
}
void normalise(float* y, std::int64_t n, int dim, const FeatureStats& st) {
  if (st.mean.empty()) return;
  for (std::int64_t i = 0; i < n * dim; ++i) y[i] = (y[i] - st.mean[i % dim]) / st.std[i % dim];
}
// The inner-knot offsets d1, d2 held to the range of the curve fits the model learned from:
// the train labels' mean +- kOffsetRangeStd std per curve (docs/DESIGN.md §4; a network's offset
// far outside what any fitted dance has is noise that makes the limbs flail between keys).
// Before that, the energy calibration's offset_gain (config.h EnergyCalibration) scales each
// offset's deviation from the labels' mean: an L2 regression shrinks it towards the mean.
constexpr float kOffsetRangeStd = 3.0f;
void hold_offsets_to_labels(CurveParamVector& p, const FeatureStats& labels, double gain) {
  if (labels.mean.empty()) return;
  const auto g = static_cast<float>(gain);
  for (const int i : kOffsetParamIndices) {
    const float lo = labels.mean[i] - kOffsetRangeStd * labels.std[i];
    const float hi = labels.mean[i] + kOffsetRangeStd * labels.std[i];
    if (g != 1.0f) p[i] = labels.mean[i] + g * (p[i] - labels.mean[i]);
    if (std::isfinite(p[i])) p[i] = std::clamp(p[i], lo, hi);
  }
}
}  // namespace

Generator::Generator(const std::filesystem::path& model_file) : impl_(std::make_unique<Impl>()) {
  impl_->source = model_file.string();
  impl_->init(ModelView::open(model_file));
}

Generator::Generator(const ModelFile& model, std::string source) : impl_(std::make_unique<Impl>()) {
  impl_->source = std::move(source);
  impl_->init(ModelView::of(model, impl_->source));
}

Generator::~Generator() = default;
Generator::Generator(Generator&&) noexcept = default;
Generator& Generator::operator=(Generator&&) noexcept = default;

const ModelConfig& Generator::config() const { return impl_->config; }

void Generator::release_derived() const {
  if (impl_->stage1) impl_->stage1->release_derived();
  if (impl_->stage2) impl_->stage2->release_derived();
}

std::size_t Generator::own_weight_bytes() const {
  return (impl_->stage1 ? impl_->stage1->own_weight_bytes() : 0) + (impl_->stage2 ? impl_->stage2->own_weight_bytes() : 0);
}

std::int64_t Generator::parameter_count(int stage) const {
  return stage == 1 ? impl_->params1 : stage == 2 ? impl_->params2 : 0;
}

KeyPoseResult Generator::generate_key_poses(const std::vector<audio::StepFeatures>& per_beat,
                                            std::uint64_t seed) const {
  const Impl& m = *impl_;
  if (m.config.kind != ModelKind::kDanceformer)
    throw usage_error(m.source, ": a ", to_string(m.config.kind), " model has no key-pose stage");
  KeyPoseResult r;
  if (per_beat.empty()) return r;
  const auto n = static_cast<std::int64_t>(per_beat.size());
  const auto x = m.features(per_beat.front().data(), n, audio::kStepFeatureDim, m.config.stats1);
  const auto z = noise_values(seed, m.config.stage1.noise_dim);
  auto y = m.stage1->generate(x.data(), n, z.data(), nullptr);
  denormalise(y.data(), n, kKeyPoseDim, m.config.targets1);
  r.raw.resize(per_beat.size());
  r.poses.reserve(per_beat.size());
  for (std::int64_t i = 0; i < n; ++i) {
    std::memcpy(r.raw[i].data(), y.data() + i * kKeyPoseDim, kKeyPoseDim * sizeof(float));
    r.poses.push_back(decode_key_pose(r.raw[i], m.config.key_pose_frame));
  }
  return r;
}

std::vector<CurveParamVector> Generator::generate_curve_params(
    const std::vector<audio::StepFeatures>& per_segment, const std::vector<motion::Pose>& key_poses,
    std::uint64_t seed, bool sanitize, int key_every) const {
  const Impl& m = *impl_;
  if (!m.stage2) throw usage_error(m.source, ": a ", to_string(m.config.kind), " model has no curve stage");
  if (key_poses.size() != per_segment.size() + 1)
    throw input_error(m.source, ": stage 2 needs one key pose more than segments (", key_poses.size(),
                      " key poses for ", per_segment.size(), " segments)");
  std::vector<CurveParamVector> out;
  if (per_segment.empty()) return out;
  const auto n = static_cast<std::int64_t>(per_segment.size());
  const auto x = m.features(per_segment.front().data(), n, audio::kStepFeatureDim, m.config.stats2);
  std::vector<float> kp(static_cast<size_t>((n + 1) * kKeyPoseDim));
  for (std::int64_t i = 0; i <= n; ++i) {
    const KeyPoseVector v = encode_key_pose(key_poses[i], m.config.key_pose_frame, m.config.rotation_signs);
    std::memcpy(kp.data() + i * kKeyPoseDim, v.data(), sizeof(v));
  }
  normalise(kp.data(), n + 1, kKeyPoseDim, m.config.targets1);
  const std::uint64_t seed2 = stage2_seed(seed);
  const auto z = noise_values(seed2, m.config.stage2.noise_dim);
  auto y = m.stage2->generate(x.data(), n, z.data(), kp.data());
  denormalise(y.data(), n, kCurveParamDim, m.config.targets2);
  out.resize(per_segment.size());
  for (std::int64_t i = 0; i < n; ++i) {
    std::memcpy(out[i].data(), y.data() + i * kCurveParamDim, kCurveParamDim * sizeof(float));
    if (sanitize) {
      hold_offsets_to_labels(out[i], m.config.targets2, m.config.energy.offset_gain_for(key_every));
      sanitize_curve_params(out[i]);
    }
  }
  return out;
}

std::vector<motion::Pose> Generator::generate_frames(const std::vector<FrameFeatures>& per_frame,
                                                     std::uint64_t seed) const {
  const Impl& m = *impl_;
  if (m.config.kind != ModelKind::kCurveToFrames)
    throw usage_error(m.source, ": a ", to_string(m.config.kind), " model does not predict frames");
  std::vector<motion::Pose> out;
  if (per_frame.empty()) return out;
  const auto n = static_cast<std::int64_t>(per_frame.size());
  const auto x = m.features(per_frame.front().data(), n, audio::kFrameFeatureDim, m.config.stats1);
  const auto z = noise_values(seed, m.config.stage1.noise_dim);
  auto y = m.stage1->generate(x.data(), n, z.data(), nullptr);
  denormalise(y.data(), n, kKeyPoseDim, m.config.targets1);
  out.reserve(per_frame.size());
  for (std::int64_t i = 0; i < n; ++i) {
    KeyPoseVector v;
    std::memcpy(v.data(), y.data() + i * kKeyPoseDim, sizeof(v));
    out.push_back(decode_key_pose(v, m.config.key_pose_frame));
  }
  return out;
}

}  // namespace df::model

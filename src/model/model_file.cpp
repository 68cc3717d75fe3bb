// The model file format (model_file.h) and the Torch side of the generator (generator.h).
#include "model/model_file.h"

#include <ATen/core/grad_mode.h>
#include <c10/util/Exception.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "model/generator.h"

namespace df::model {

static_assert(std::endian::native == std::endian::little, "the model file is little-endian");

namespace {

constexpr char kMagic[8] = {'D', 'F', 'M', 'O', 'D', 'E', 'L', '\x1a'};
constexpr std::size_t kFixedHeader = 24;  // magic + version + flags + header length

template <typename T>
void put(std::vector<std::uint8_t>& out, T v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

template <typename T>
T get(const std::vector<std::uint8_t>& in, std::size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof(T));
  return v;
}

std::string shape_text(at::IntArrayRef s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
  return r + "]";
}

// Runs f, turning LibTorch's exceptions into df::Error naming `source`.
template <typename F>
auto torch_guard(const std::string& source, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const c10::Error& e) {
    throw model_error(source, ": LibTorch error: ", e.what_without_backtrace());
  }
}

}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc) {
  // ref: zlib crc32(), reflected CRC-32 with polynomial 0xEDB88320.
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (std::size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

Model Model::create(const ModelConfig& config, bool with_discriminators, std::uint64_t seed) {
  config.validate();
  at::manual_seed(seed);
  Model m;
  m.config = config;
  m.stage1 = DanTrans(config.stage1);
  if (config.has_stage2()) m.stage2 = DanTrans(config.stage2);
  if (with_discriminators) {
    m.disc1 = Discriminator(config.stage1);
    if (config.has_stage2()) m.disc2 = Discriminator(config.stage2);
  }
  return m;
}

std::vector<std::pair<std::string, Tensor>> Model::named_tensors() const {
  std::vector<std::pair<std::string, Tensor>> out;
  auto add = [&](const std::string& prefix, const torch::nn::Module* mod) {
    if (!mod) return;
    for (const auto& p : mod->named_parameters(true)) out.emplace_back(prefix + p.key(), p.value());
    for (const auto& b : mod->named_buffers(true)) out.emplace_back(prefix + b.key(), b.value());
  };
  add("stage1.", stage1 ? stage1.get() : nullptr);
  add("stage2.", stage2 ? stage2.get() : nullptr);
  add("disc1.", disc1 ? disc1.get() : nullptr);
  add("disc2.", disc2 ? disc2.get() : nullptr);
  return out;
}

void Model::eval() {
  if (stage1) stage1->eval();
  if (stage2) stage2->eval();
  if (disc1) disc1->eval();
  if (disc2) disc2->eval();
}

std::vector<std::uint8_t> model_to_bytes(const Model& m) {
  return torch_guard("model file", [&] {
    nlohmann::json tensors = nlohmann::json::array();
    const auto named = m.named_tensors();
    for (const auto& [name, t] : named) tensors.push_back({{"name", name}, {"shape", t.sizes().vec()}});
    nlohmann::json header{{"config", nlohmann::json::parse(to_json_text(m.config))},
                          {"tensors", tensors}};
    const std::string h = header.dump();
    std::vector<std::uint8_t> out(kMagic, kMagic + 8);
    put<std::uint32_t>(out, kModelFileVersion);
    put<std::uint32_t>(out, m.has_discriminators() ? 1u : 0u);
    put<std::uint64_t>(out, h.size());
    out.insert(out.end(), h.begin(), h.end());
    for (const auto& [name, t] : named) {
      Tensor c = t.detach().to(at::kFloat).contiguous();
      const auto* p = reinterpret_cast<const std::uint8_t*>(c.data_ptr<float>());
      out.insert(out.end(), p, p + c.numel() * sizeof(float));
    }
    put<std::uint32_t>(out, crc32(out.data(), out.size()));
    return out;
  });
}

Model model_from_bytes(const std::vector<std::uint8_t>& in, const std::string& source) {
  const std::size_t size = in.size();
  if (size < kFixedHeader + 4)
    throw model_error(source, ": truncated or not a model file (", size, " bytes; a model file has at least ",
                      kFixedHeader + 4, ")");
  if (std::memcmp(in.data(), kMagic, 8) != 0)
    throw model_error(source, ": not a danceformer model file (wrong magic bytes)");
  const auto version = get<std::uint32_t>(in, 8);
  if (version != kModelFileVersion)
    throw model_error(source, ": model file version ", version, " is not supported (this build reads version ",
                      kModelFileVersion, ")");
  const auto flags = get<std::uint32_t>(in, 12);
  const auto hlen = get<std::uint64_t>(in, 16);
  if (hlen > size - kFixedHeader - 4)
    throw model_error(source, ": truncated (header of ", hlen, " bytes in a file of ", size, ")");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(in.begin() + kFixedHeader, in.begin() + kFixedHeader + static_cast<std::ptrdiff_t>(hlen));
  } catch (const nlohmann::json::exception& e) {
    throw model_error(source, ": corrupted header (", e.what(), ")");
  }
  if (!header.is_object() || !header.contains("config") || !header.contains("tensors") ||
      !header["tensors"].is_array())
    throw model_error(source, ": corrupted header (no config or tensor list)");
  struct Entry {
    std::vector<int64_t> shape;
    std::size_t offset;
    int64_t count;
  };
  std::map<std::string, Entry> entries;
  std::size_t offset = kFixedHeader + hlen;
  try {
    for (const auto& t : header["tensors"]) {
      Entry e{t.at("shape").get<std::vector<int64_t>>(), offset, 1};
      for (int64_t s : e.shape) {
        if (s < 0 || s > (int64_t{1} << 32)) throw model_error(source, ": corrupted header (bad tensor shape)");
        e.count *= s;
      }
      if (e.count > static_cast<int64_t>(size)) throw model_error(source, ": truncated (tensor larger than the file)");
      offset += static_cast<std::size_t>(e.count) * sizeof(float);
      if (!entries.emplace(t.at("name").get<std::string>(), e).second)
        throw model_error(source, ": corrupted header (tensor ", t.at("name").get<std::string>(), " twice)");
    }
  } catch (const nlohmann::json::exception& e) {
    throw model_error(source, ": corrupted header (", e.what(), ")");
  }
  const std::size_t expected = offset + 4;
  if (size < expected)
    throw model_error(source, ": truncated (", size, " bytes, the header describes ", expected, ")");
  if (size > expected)
    throw model_error(source, ": ", size - expected, " unexpected bytes after the weights");
  const auto stored_crc = get<std::uint32_t>(in, size - 4);
  if (crc32(in.data(), size - 4) != stored_crc)
    throw model_error(source, ": checksum mismatch (the file is corrupted)");
  const ModelConfig cfg = model_config_from_json_text(header["config"].dump(), source);
  cfg.validate(source);
  // Before any allocation: a config whose networks cannot fit in the weights the file holds is
  // refused here, so that a small file with a huge config cannot make Model::create allocate
  // gigabytes (found by review, docs/HARDENING.md F3). The bound counts only the encoder
  // (in_proj + per layer Q, K, V, O and the feed-forward): a lower bound of every network.
  {
    const auto held = static_cast<double>(offset - (kFixedHeader + hlen)) / 4.0;
    auto encoder_floor = [](const NetConfig& n) {
      const double d = n.d_model;
      return static_cast<double>(n.input_dim) * d + n.n_enc * (4.0 * d * d + 2.0 * d * n.enc_ff);
    };
    double need = encoder_floor(cfg.stage1);
    if (cfg.kind != "curve_to_frames") need += encoder_floor(cfg.stage2);
    if (need > held)
      throw model_error(source, ": mismatched weights: the config's networks need at least ",
                        static_cast<long long>(need), " weights, the file holds ", static_cast<long long>(held));
  }
  return torch_guard(source, [&] {
    Model m = Model::create(cfg, (flags & 1u) != 0, 0);
    at::NoGradGuard no_grad;
    const auto named = m.named_tensors();
    for (const auto& [name, t] : named) {
      auto it = entries.find(name);
      if (it == entries.end())
        throw model_error(source, ": mismatched weights: tensor ", name, " of the config's network is missing");
      if (it->second.shape != t.sizes().vec())
        throw model_error(source, ": mismatched weights: tensor ", name, " has shape ", shape_text(it->second.shape),
                          ", the config's network needs ", shape_text(t.sizes()));
      Tensor dst = t;
      if (!dst.is_contiguous() || dst.scalar_type() != at::kFloat)
        throw internal_error(source, ": tensor ", name, " is not contiguous float");
      std::memcpy(dst.data_ptr<float>(), in.data() + it->second.offset,
                  static_cast<std::size_t>(it->second.count) * sizeof(float));
    }
    if (entries.size() != named.size()) {
      for (const auto& [name, e] : entries) {
        bool used = false;
        for (const auto& n : named) used = used || n.first == name;
        if (!used) throw model_error(source, ": mismatched weights: tensor ", name, " is not in the config's network");
      }
    }
    m.eval();
    return m;
  });
}

void save_model_file(const std::filesystem::path& path, const Model& m) {
  const auto bytes = model_to_bytes(m);
  write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
}

Model load_model_file(const std::filesystem::path& path) {
  std::vector<std::uint8_t> bytes;
  try {
    bytes = read_file_bytes(path);
  } catch (const Error& e) {
    throw model_error(e.what());  // a missing model is a model error (exit code 3)
  }
  return model_from_bytes(bytes, path.string());
}

// ---------------------------------------------------------------- generator

struct Generator::Impl {
  std::shared_ptr<Model> model;
  std::string source;

  Tensor features(const float* data, int64_t n, int dim, const FeatureStats& st) const {
    for (int64_t i = 0; i < n * dim; ++i) {
      if (!std::isfinite(data[i]))
        throw input_error(source, ": input feature ", i % dim, " of step ", i / dim, " is not finite");
    }
    Tensor x = at::empty({1, n, dim});
    std::memcpy(x.data_ptr<float>(), data, static_cast<std::size_t>(n * dim) * sizeof(float));
    if (!st.mean.empty()) {
      // ref: DESIGN.md §3 "Feature normalisation": (x - mean) / std per dimension.
      Tensor mean = at::tensor(st.mean), sd = at::tensor(st.std);
      x = (x - mean) / sd;
    }
    return x;
  }
};

Generator::Generator(const std::filesystem::path& model_file) : impl_(std::make_unique<Impl>()) {
  impl_->model = std::make_shared<Model>(load_model_file(model_file));
  impl_->source = model_file.string();
}

Generator::Generator(std::shared_ptr<Model> model, std::string source) : impl_(std::make_unique<Impl>()) {
  if (!model || !model->stage1) throw internal_error("Generator: no model");
  model->eval();
  impl_->model = std::move(model);
  impl_->source = std::move(source);
}

Generator::~Generator() = default;
Generator::Generator(Generator&&) noexcept = default;
Generator& Generator::operator=(Generator&&) noexcept = default;

const ModelConfig& Generator::config() const { return impl_->model->config; }

std::int64_t Generator::parameter_count(int stage) const {
  Model& m = *impl_->model;
  if (stage == 1) return m.stage1->parameter_count();
  if (stage == 2 && m.stage2) return m.stage2->parameter_count();
  return 0;
}

KeyPoseResult Generator::generate_key_poses(const std::vector<audio::StepFeatures>& per_beat,
                                            std::uint64_t seed) const {
  Model& m = *impl_->model;
  if (m.config.kind != "danceformer")
    throw usage_error(impl_->source, ": a ", m.config.kind, " model has no key-pose stage");
  KeyPoseResult r;
  if (per_beat.empty()) return r;
  return torch_guard(impl_->source, [&] {
    const int64_t n = static_cast<int64_t>(per_beat.size());
    Tensor x = impl_->features(per_beat.front().data(), n, audio::kStepFeatureDim, m.config.stats1);
    Tensor y = m.stage1->generate(x, noise_for_seed(seed, m.config.stage1.noise_dim)).contiguous();
    const float* p = y.data_ptr<float>();
    r.raw.resize(per_beat.size());
    r.poses.reserve(per_beat.size());
    for (int64_t i = 0; i < n; ++i) {
      std::memcpy(r.raw[i].data(), p + i * kKeyPoseDim, kKeyPoseDim * sizeof(float));
      r.poses.push_back(decode_key_pose(r.raw[i]));
    }
    return r;
  });
}

std::vector<CurveParamVector> Generator::generate_curve_params(
    const std::vector<audio::StepFeatures>& per_segment, const std::vector<motion::Pose>& key_poses,
    std::uint64_t seed, bool sanitize) const {
  Model& m = *impl_->model;
  if (!m.stage2) throw usage_error(impl_->source, ": a ", m.config.kind, " model has no curve stage");
  if (key_poses.size() != per_segment.size() + 1)
    throw input_error(impl_->source, ": stage 2 needs one key pose more than segments (", key_poses.size(),
                      " key poses for ", per_segment.size(), " segments)");
  std::vector<CurveParamVector> out;
  if (per_segment.empty()) return out;
  return torch_guard(impl_->source, [&] {
    const int64_t n = static_cast<int64_t>(per_segment.size());
    Tensor x = impl_->features(per_segment.front().data(), n, audio::kStepFeatureDim, m.config.stats2);
    Tensor kp = at::empty({1, n + 1, kKeyPoseDim});
    for (int64_t i = 0; i <= n; ++i) {
      const KeyPoseVector v = encode_key_pose(key_poses[i]);
      std::memcpy(kp.data_ptr<float>() + i * kKeyPoseDim, v.data(), sizeof(v));
    }
    const std::uint64_t seed2 = seed ^ 0xD1B54A32D192ED03ull;
    Tensor y = m.stage2->generate(x, noise_for_seed(seed2, m.config.stage2.noise_dim), kp).contiguous();
    const float* p = y.data_ptr<float>();
    out.resize(per_segment.size());
    for (int64_t i = 0; i < n; ++i) {
      std::memcpy(out[i].data(), p + i * kCurveParamDim, kCurveParamDim * sizeof(float));
      if (sanitize) sanitize_curve_params(out[i]);
    }
    return out;
  });
}

std::vector<motion::Pose> Generator::generate_frames(const std::vector<FrameFeatures>& per_frame,
                                                     std::uint64_t seed) const {
  Model& m = *impl_->model;
  if (m.config.kind != "curve_to_frames")
    throw usage_error(impl_->source, ": a ", m.config.kind, " model does not predict frames");
  std::vector<motion::Pose> out;
  if (per_frame.empty()) return out;
  return torch_guard(impl_->source, [&] {
    const int64_t n = static_cast<int64_t>(per_frame.size());
    Tensor x = impl_->features(per_frame.front().data(), n, audio::kFrameFeatureDim, m.config.stats1);
    Tensor y = m.stage1->generate(x, noise_for_seed(seed, m.config.stage1.noise_dim)).contiguous();
    const float* p = y.data_ptr<float>();
    out.reserve(per_frame.size());
    for (int64_t i = 0; i < n; ++i) {
      KeyPoseVector v;
      std::memcpy(v.data(), p + i * kKeyPoseDim, sizeof(v));
      out.push_back(decode_key_pose(v));
    }
    return out;
  });
}

}  // namespace df::model

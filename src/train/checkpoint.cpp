#include "train/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <regex>

#include "base/error.h"
#include "base/file.h"

namespace df::train {

namespace {

constexpr char kMagic[8] = {'D', 'F', 'C', 'K', 'P', 'T', '\x1a', '\n'};
constexpr std::uint32_t kVersion = 1;

template <typename T>
void put(std::vector<std::uint8_t>& out, T v) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // little-endian hosts (x86-64, aarch64)
  out.insert(out.end(), b, b + sizeof(T));
}
template <typename T>
T get(const std::vector<std::uint8_t>& in, std::size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof(T));
  return v;
}
void put_section(std::vector<std::uint8_t>& out, const std::vector<std::uint8_t>& s) {
  put<std::uint64_t>(out, s.size());
  out.insert(out.end(), s.begin(), s.end());
}
void put_floats(std::vector<std::uint8_t>& out, const at::Tensor& t) {
  at::Tensor c = t.detach().to(at::kFloat).contiguous();
  const auto* p = reinterpret_cast<const std::uint8_t*>(c.data_ptr<float>());
  out.insert(out.end(), p, p + c.numel() * sizeof(float));
}

std::vector<at::Tensor> opt_params(const torch::optim::Adam& opt) {
  std::vector<at::Tensor> ps;
  for (const auto& g : opt.param_groups())
    for (const auto& p : g.params()) ps.push_back(p);
  return ps;
}

std::string state_key(const at::Tensor& p) { return c10::guts::to_string(p.unsafeGetTensorImpl()); }

std::vector<std::uint8_t> optimizer_bytes(const torch::optim::Adam& opt) {
  std::vector<std::uint8_t> out;
  const auto& state = opt.state();
  for (const auto& p : opt_params(opt)) {
    auto it = state.find(state_key(p));
    if (it == state.end()) {
      put<std::uint8_t>(out, 0);
      continue;
    }
    const auto& s = static_cast<const torch::optim::AdamParamState&>(*it->second);
    put<std::uint8_t>(out, 1);
    put<std::int64_t>(out, s.step());
    put_floats(out, s.exp_avg());
    put_floats(out, s.exp_avg_sq());
  }
  return out;
}

}  // namespace

std::filesystem::path checkpoint_path(const std::filesystem::path& dir, std::int64_t step) {
  char name[64];
  std::snprintf(name, sizeof name, "ckpt-%08lld.dfckpt", static_cast<long long>(step));
  return dir / name;
}

std::vector<std::filesystem::path> list_checkpoints(const std::filesystem::path& dir) {
  std::vector<std::pair<long long, std::filesystem::path>> found;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return {};
  static const std::regex re("ckpt-([0-9]{8})\\.dfckpt");
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    std::smatch m;
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && std::regex_match(name, m, re)) found.emplace_back(std::stoll(m[1]), e.path());
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<std::filesystem::path> out;
  for (auto& f : found) out.push_back(f.second);
  return out;
}

std::vector<std::uint8_t> checkpoint_to_bytes(const CheckpointState& s, const nn::Model& m,
                                              const torch::optim::Adam& opt_g,
                                              const torch::optim::Adam& opt_d) {
  std::vector<std::uint8_t> out(kMagic, kMagic + 8);
  put<std::uint32_t>(out, kVersion);
  nlohmann::json j{{"step", s.step},
                   {"options", nlohmann::json::parse(s.options_json)},
                   {"sampler_state", std::to_string(s.sampler_state)},
                   {"val_history", nlohmann::json::parse(s.val_history_json)}};
  const std::string js = j.dump();
  put_section(out, std::vector<std::uint8_t>(js.begin(), js.end()));
  put_section(out, nn::model_to_bytes(m));
  put_section(out, optimizer_bytes(opt_g));
  put_section(out, optimizer_bytes(opt_d));
  at::Tensor rng = at::detail::getDefaultCPUGenerator().get_state().contiguous();
  const auto* rp = rng.data_ptr<std::uint8_t>();
  put_section(out, std::vector<std::uint8_t>(rp, rp + rng.numel()));
  put<std::uint32_t>(out, model::crc32(out.data(), out.size()));
  return out;
}

void save_checkpoint(const std::filesystem::path& path, const CheckpointState& s, const nn::Model& m,
                     const torch::optim::Adam& opt_g, const torch::optim::Adam& opt_d) {
  const auto bytes = checkpoint_to_bytes(s, m, opt_g, opt_d);
  write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
}

LoadedCheckpoint load_checkpoint(const std::filesystem::path& path) {
  const std::string src = path.string();
  std::vector<std::uint8_t> in;
  try {
    in = read_file_bytes(path);
  } catch (const df::Error& e) {
    throw model_error(e.what());
  }
  if (in.size() < 12 + 4 || std::memcmp(in.data(), kMagic, 8) != 0)
    throw model_error(src, ": not a danceformer checkpoint (wrong magic or too short)");
  if (get<std::uint32_t>(in, 8) != kVersion)
    throw model_error(src, ": checkpoint version ", get<std::uint32_t>(in, 8), " is not supported");
  std::vector<std::vector<std::uint8_t>> sec;
  std::size_t at = 12;
  for (int i = 0; i < 5; ++i) {
    if (at + 8 > in.size() - 4) throw model_error(src, ": truncated checkpoint (section ", i + 1, " missing)");
    const auto n = get<std::uint64_t>(in, at);
    at += 8;
    if (n > in.size() - 4 - at) throw model_error(src, ": truncated checkpoint (section ", i + 1, " cut short)");
    sec.emplace_back(in.begin() + static_cast<std::ptrdiff_t>(at), in.begin() + static_cast<std::ptrdiff_t>(at + n));
    at += n;
  }
  if (at + 4 != in.size()) throw model_error(src, ": ", in.size() - at - 4, " unexpected bytes in the checkpoint");
  if (model::crc32(in.data(), in.size() - 4) != get<std::uint32_t>(in, in.size() - 4))
    throw model_error(src, ": checksum mismatch (the checkpoint is corrupted)");
  LoadedCheckpoint c{{}, nn::model_from_bytes(sec[1], src), std::move(sec[2]), std::move(sec[3]),
                     std::move(sec[4])};
  try {
    const auto j = nlohmann::json::parse(sec[0].begin(), sec[0].end());
    c.state.step = j.at("step").get<std::int64_t>();
    c.state.options_json = j.at("options").dump();
    c.state.sampler_state = std::stoull(j.at("sampler_state").get<std::string>());
    c.state.val_history_json = j.at("val_history").dump();
  } catch (const std::exception& e) {
    throw model_error(src, ": bad checkpoint state (", e.what(), ")");
  }
  return c;
}

void apply_optimizer_state(torch::optim::Adam& opt, const std::vector<std::uint8_t>& in,
                           const std::string& source) {
  auto& state = opt.state();
  state.clear();
  std::size_t at = 0;
  for (const auto& p : opt_params(opt)) {
    if (at + 1 > in.size()) throw model_error(source, ": optimizer state too short");
    const auto present = in[at++];
    if (!present) continue;
    const std::size_t n = static_cast<std::size_t>(p.numel());
    if (at + 8 + 2 * n * sizeof(float) > in.size()) throw model_error(source, ": optimizer state too short");
    auto s = std::make_unique<torch::optim::AdamParamState>();
    s->step(get<std::int64_t>(in, at));
    at += 8;
    auto read = [&] {
      at::Tensor t = at::empty(p.sizes(), at::kFloat);
      std::memcpy(t.data_ptr<float>(), in.data() + at, n * sizeof(float));
      at += n * sizeof(float);
      return t;
    };
    s->exp_avg(read());
    s->exp_avg_sq(read());
    state[state_key(p)] = std::move(s);
  }
  if (at != in.size()) throw model_error(source, ": optimizer state does not match the model's parameters");
}

void apply_rng_state(const std::vector<std::uint8_t>& bytes, const std::string& source) {
  try {
    at::Tensor t = at::empty({static_cast<int64_t>(bytes.size())}, at::kByte);
    std::memcpy(t.data_ptr<std::uint8_t>(), bytes.data(), bytes.size());
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(t);
  } catch (const std::exception& e) {
    throw model_error(source, ": bad random generator state (", e.what(), ")");
  }
}

}  // namespace df::train

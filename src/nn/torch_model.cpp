// LibTorch networks <-> the Torch-free model file (torch_model.h).
#include "nn/torch_model.h"

#include <ATen/core/grad_mode.h>
#include <c10/util/Exception.h>

#include <cstring>

#include "base/error.h"

namespace df::nn {

using namespace df::model;  // the networks' config, formats and tensor table

namespace {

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

ModelFile to_model_file(const Model& m) {
  return torch_guard("model file", [&] {
    ModelFile f;
    f.config = m.config;
    f.discriminators = m.has_discriminators();
    for (const auto& [name, t] : m.named_tensors()) {
      Tensor c = t.detach().to(at::kFloat).contiguous();
      const float* p = c.data_ptr<float>();
      f.tensors.push_back({name, c.sizes().vec(), std::vector<float>(p, p + c.numel())});
    }
    return f;
  });
}

namespace {

// The modules for a file that ModelFile::validate accepted (model_file_from_bytes validates).
Model modules_from_validated(const ModelFile& file, const std::string& source) {
  return torch_guard(source, [&] {
    Model m = Model::create(file.config, file.discriminators, 0);
    at::NoGradGuard no_grad;
    const auto named = m.named_tensors();
    // validate() checked the file against model_tensor_specs; the modules must agree with the
    // specs too (a mismatch here is a bug in one of them, not a bad file).
    if (named.size() != file.tensors.size())
      throw internal_error(source, ": the LibTorch networks have ", named.size(), " tensors, the specs ",
                           file.tensors.size());
    for (const auto& [name, t] : named) {
      const NamedTensor* src = file.find(name);
      if (!src || src->shape != t.sizes().vec())
        throw internal_error(source, ": LibTorch tensor ", name, " does not match model_tensor_specs");
      if (!t.is_contiguous() || t.scalar_type() != at::kFloat)
        throw internal_error(source, ": tensor ", name, " is not contiguous float");
      std::memcpy(t.data_ptr<float>(), src->values.data(), src->values.size() * sizeof(float));
    }
    m.eval();
    return m;
  });
}

}  // namespace

Model model_from_file(const ModelFile& file, const std::string& source) {
  file.validate(source);
  return modules_from_validated(file, source);
}

std::vector<std::uint8_t> model_to_bytes(const Model& m) { return model_file_to_bytes(to_model_file(m)); }

Model model_from_bytes(const std::vector<std::uint8_t>& bytes, const std::string& source) {
  return modules_from_validated(model_file_from_bytes(bytes, source), source);
}

void save_model_file(const std::filesystem::path& path, const Model& m) { write_model_file(path, to_model_file(m)); }

Model load_model_file(const std::filesystem::path& path) {
  return modules_from_validated(read_model_file(path), path.string());
}

}  // namespace df::nn

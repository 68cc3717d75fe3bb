#include "model/layout.h"

#include <algorithm>
#include <cmath>

namespace df::model {

std::int64_t TensorSpec::numel() const {
  std::int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

namespace layout {

namespace {

constexpr std::int64_t J = kNumJoints;

std::string join(const std::string& path, const std::string& name) { return path.empty() ? name : path + "." + name; }

TensorSpec uniform(const std::string& name, std::vector<std::int64_t> shape, std::int64_t fan_in) {
  // ref: torch.nn.Linear's default init bound 1/sqrt(fan_in) (kaiming_uniform with a = sqrt(5)).
  return {name, std::move(shape), TensorSpec::Init::kUniform,
          1.0 / std::sqrt(static_cast<double>(std::max<std::int64_t>(fan_in, 1))), false};
}
TensorSpec fixed(const std::string& name, std::vector<std::int64_t> shape, TensorSpec::Init init, bool buffer = false) {
  return {name, std::move(shape), init, 0, buffer};
}

Linear linear(const std::string& p, int in, int out) {
  return {p, in, out, uniform(join(p, "weight"), {out, in}, in), uniform(join(p, "bias"), {out}, in)};
}
JointLinear joint_linear(const std::string& p, int in, int out) {
  return {p, in, out, uniform(join(p, "weight"), {J, in, out}, in), uniform(join(p, "bias"), {J, out}, in)};
}
LayerNorm layer_norm(const std::string& p, int d) {
  return {p, d, fixed(join(p, "weight"), {d}, TensorSpec::Init::kOnes),
          fixed(join(p, "bias"), {d}, TensorSpec::Init::kZeros)};
}
JointLayerNorm joint_layer_norm(const std::string& p, int f) {
  return {p, f, fixed(join(p, "gamma"), {J, f}, TensorSpec::Init::kOnes),
          fixed(join(p, "beta"), {J, f}, TensorSpec::Init::kZeros)};
}
JointFc joint_fc(const std::string& p, int f) {
  const std::string b = join(p, "bn");
  JointBatchNorm bn{b, f, fixed(join(b, "gamma"), {J, f}, TensorSpec::Init::kOnes),
                    fixed(join(b, "beta"), {J, f}, TensorSpec::Init::kZeros),
                    fixed(join(b, "running_mean"), {J, f}, TensorSpec::Init::kZeros, true),
                    fixed(join(b, "running_var"), {J, f}, TensorSpec::Init::kOnes, true)};
  return {p, std::move(bn), joint_linear(join(p, "lin"), f, f)};
}
Kpm kpm(const std::string& p, int f, int blocks) {
  Kpm k{p, {}};
  for (int b = 0; b < blocks; ++b) {
    const std::string q = join(p, "block" + std::to_string(b));
    k.blocks.push_back({q, joint_fc(join(q, "fk"), f), joint_fc(join(q, "ik"), f)});
  }
  return k;
}
SkeletonGcn gcn(const std::string& p, int f) {
  SkeletonGcn g{p, fixed(join(p, "adjacency"), {J, J}, TensorSpec::Init::kAdjacency, true), {}};
  for (int l = 0; l < 2; ++l) g.layers.push_back(linear(join(p, "layer" + std::to_string(l)), f, f));
  return g;
}
RelativeBias rel(const std::string& p, const NetConfig& cfg, int heads, bool causal) {
  RelativeBias r{p, heads, causal, std::nullopt};
  if (cfg.attention == Attention::kLearned) {
    // Offsets -(window-1)..0 (causal) or -half..half.
    const std::int64_t w = cfg.window, span = causal ? w : 2 * ((w - 1) / 2) + 1;
    r.learned = fixed(join(p, "learned"), {heads, span}, TensorSpec::Init::kZeros);
  }
  return r;
}
MultiHeadAttention mha(const std::string& p, const NetConfig& cfg, int d, int heads, bool causal) {
  return {p,
          d,
          heads,
          linear(join(p, "wq"), d, d),
          linear(join(p, "wk"), d, d),
          linear(join(p, "wv"), d, d),
          linear(join(p, "wo"), d, d),
          rel(join(p, "rel"), cfg, heads, causal)};
}
StructuredAttention structured(const std::string& p, const NetConfig& cfg, int kv, bool self, bool causal) {
  const int f = cfg.joint_features;
  return {p,
          kv,
          f,
          self,
          joint_linear(join(p, "wq"), f, f),
          uniform(join(p, "wk"), {J, kv, f}, kv),
          uniform(join(p, "wv"), {J, kv, f}, kv),
          uniform(join(p, "bk"), {J, f}, kv),
          uniform(join(p, "bv"), {J, f}, kv),
          rel(join(p, "rel"), cfg, static_cast<int>(J), causal)};
}

// ---- flattening, in the order of the builders above (= LibTorch's registration order)

using Out = std::vector<TensorSpec>;
void add(Out& o, const TensorSpec& s) { o.push_back(s); }
void add(Out& o, const Linear& l) { o.insert(o.end(), {l.weight, l.bias}); }
void add(Out& o, const JointLinear& l) { o.insert(o.end(), {l.weight, l.bias}); }
void add(Out& o, const LayerNorm& l) { o.insert(o.end(), {l.weight, l.bias}); }
void add(Out& o, const JointLayerNorm& l) { o.insert(o.end(), {l.gamma, l.beta}); }
void add(Out& o, const JointFc& l) {
  o.insert(o.end(), {l.bn.gamma, l.bn.beta, l.bn.running_mean, l.bn.running_var});
  add(o, l.lin);
}
void add(Out& o, const Kpm& k) {
  for (const auto& b : k.blocks) {
    add(o, b.fk);
    add(o, b.ik);
  }
}
void add(Out& o, const SkeletonGcn& g) {
  add(o, g.adjacency);
  for (const auto& l : g.layers) add(o, l);
}
void add(Out& o, const RelativeBias& r) {
  if (r.learned) add(o, *r.learned);
}
void add(Out& o, const MultiHeadAttention& m) {
  for (const Linear* l : {&m.wq, &m.wk, &m.wv, &m.wo}) add(o, *l);
  add(o, m.rel);
}
void add(Out& o, const StructuredAttention& s) {
  add(o, s.wq);
  o.insert(o.end(), {s.wk, s.wv, s.bk, s.bv});
  add(o, s.rel);
}
template <typename T>
void add(Out& o, const std::optional<T>& x) {
  if (x) add(o, *x);
}
void add(Out& o, const EncoderLayer& l) {
  add(o, l.attn);
  add(o, l.ff1);
  add(o, l.ff2);
  add(o, l.ln1);
  add(o, l.ln2);
}
void add(Out& o, const DecoderLayer& l) {
  add(o, l.s_self);
  add(o, l.s_cross);
  add(o, l.kpm);
  add(o, l.gcn);
  add(o, l.jln1);
  add(o, l.jln2);
  add(o, l.jln3);
  add(o, l.m_self);
  add(o, l.m_cross);
  add(o, l.ff1);
  add(o, l.ff2);
  add(o, l.ln1);
  add(o, l.ln2);
  add(o, l.ln3);
}

Out prefixed(Out o, const std::string& prefix) {
  for (auto& s : o) s.name = prefix + s.name;
  return o;
}

}  // namespace

std::string leaf(const std::string& path) {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}

Net net(const NetConfig& cfg) {
  Net n;
  n.config = cfg;
  const int d = cfg.d_model, f = cfg.joint_features;
  n.in_proj = linear("in_proj", cfg.input_dim, d);
  for (int i = 0; i < cfg.n_enc; ++i) {
    const std::string p = "enc" + std::to_string(i);
    n.enc.push_back({p, mha(join(p, "attn"), cfg, d, cfg.enc_heads, false), linear(join(p, "ff1"), d, cfg.enc_ff),
                     linear(join(p, "ff2"), cfg.enc_ff, d), layer_norm(join(p, "ln1"), d),
                     layer_norm(join(p, "ln2"), d)});
  }
  // The decoder input per joint: decoder_input_per_joint() values and the noise.
  const int c = cfg.decoder_input_per_joint() + cfg.noise_dim;
  if (cfg.variant == Variant::kLinear) {
    n.embed_lin = linear("embed_lin", static_cast<int>(J) * c, d);
  } else {
    n.lift = joint_linear("lift", c, f);
    if (cfg.variant == Variant::kKpm)
      n.embed_kpm = kpm("embed_kpm", f, 1);
    else
      n.embed_gcn = gcn("embed_gcn", f);
  }
  for (int i = 0; i < cfg.n_dec; ++i) {
    const std::string p = "dec" + std::to_string(i);
    DecoderLayer l;
    l.path = p;
    if (cfg.variant == Variant::kLinear) {
      l.m_self = mha(join(p, "self"), cfg, d, cfg.lin_heads, true);
      l.m_cross = mha(join(p, "cross"), cfg, d, cfg.lin_heads, false);
      l.ff1 = linear(join(p, "ff1"), d, cfg.lin_ff);
      l.ff2 = linear(join(p, "ff2"), cfg.lin_ff, d);
      l.ln1 = layer_norm(join(p, "ln1"), d);
      l.ln2 = layer_norm(join(p, "ln2"), d);
      l.ln3 = layer_norm(join(p, "ln3"), d);
    } else {
      l.s_self = structured(join(p, "self"), cfg, f, true, true);
      l.s_cross = structured(join(p, "cross"), cfg, d, false, false);
      if (cfg.variant == Variant::kKpm)
        l.kpm = kpm(join(p, "kpm"), f, cfg.kpm_blocks);
      else
        l.gcn = gcn(join(p, "gcn"), f);
      l.jln1 = joint_layer_norm(join(p, "ln1"), f);
      l.jln2 = joint_layer_norm(join(p, "ln2"), f);
      l.jln3 = joint_layer_norm(join(p, "ln3"), f);
    }
    n.dec.push_back(std::move(l));
  }
  if (cfg.variant == Variant::kLinear) {
    n.lin_head = linear("lin_head", d, cfg.output_dim());
  } else if (cfg.task == Task::kCurves) {
    n.head = joint_linear("head", f, kCurveParamsPerJoint);
    n.root_head = linear("root_head", f, kRootExtraParams);  // the root joint's features
  } else {
    n.head = joint_linear("head", f, kKeyPosePerJoint);
  }
  return n;
}

Discriminator discriminator(const NetConfig& cfg) {
  const int h = cfg.disc_hidden;
  return {linear("m1", cfg.input_dim, h), linear("m2", h, h), linear("m3", h, h),
          linear("p1", 2 * cfg.output_dim(), h),  // each step's output and its change
          linear("p2", h, h), linear("p3", h, h), linear("cls", 2 * h, 1)};
}

std::vector<TensorSpec> tensors(const Net& n, const std::string& prefix) {
  Out o;
  add(o, n.in_proj);
  for (const auto& l : n.enc) add(o, l);
  add(o, n.lift);
  add(o, n.embed_kpm);
  add(o, n.embed_gcn);
  add(o, n.embed_lin);
  for (const auto& l : n.dec) add(o, l);
  add(o, n.head);
  add(o, n.root_head);
  add(o, n.lin_head);
  return prefixed(std::move(o), prefix);
}

std::vector<TensorSpec> tensors(const Discriminator& d, const std::string& prefix) {
  Out o;
  for (const Linear* l : {&d.m1, &d.m2, &d.m3, &d.p1, &d.p2, &d.p3, &d.cls}) add(o, *l);
  return prefixed(std::move(o), prefix);
}

}  // namespace layout
}  // namespace df::model

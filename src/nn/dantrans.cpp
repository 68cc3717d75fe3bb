#include "nn/dantrans.h"

#include <ATen/Parallel.h>
#include <ATen/core/grad_mode.h>

#include <cmath>
#include <limits>

#include "base/error.h"
#include "model/formats.h"
#include "motion/skeleton.h"

namespace df::nn {

using namespace df::model;  // the networks' config, formats and tensor table

namespace {

Tensor drop(const Tensor& x, double p, bool training) {
  return (training && p > 0) ? at::dropout(x, p, true) : x;
}

at::TensorOptions i64() { return at::TensorOptions().dtype(at::kLong); }

// A fresh tensor by its spec's initialisation (layout.h).
Tensor initial(const TensorSpec& s) {
  switch (s.init) {
    case TensorSpec::Init::kUniform:
      return at::empty(s.shape).uniform_(-s.bound, s.bound);
    case TensorSpec::Init::kOnes:
      return at::ones(s.shape);
    case TensorSpec::Init::kZeros:
      return at::zeros(s.shape);
    case TensorSpec::Init::kAdjacency:
      return at::tensor(skeleton_adjacency()).reshape(s.shape);
  }
  throw internal_error("initial: unknown init of ", s.name);
}

// Registers the spec's tensor in `m` under its leaf name, as a buffer or a parameter.
Tensor add(torch::nn::Module& m, const TensorSpec& s) {
  return s.buffer ? m.register_buffer(layout::leaf(s.name), initial(s))
                  : m.register_parameter(layout::leaf(s.name), initial(s));
}

torch::nn::Linear linear(torch::nn::Module& m, const layout::Linear& l) {
  return m.register_module(layout::leaf(l.path), torch::nn::Linear(l.in, l.out));
}

torch::nn::LayerNorm layer_norm(torch::nn::Module& m, const layout::LayerNorm& l) {
  return m.register_module(layout::leaf(l.path), torch::nn::LayerNorm(torch::nn::LayerNormOptions({l.dim})));
}

template <typename Impl, typename Layout>
auto sub(torch::nn::Module& m, const NetConfig& cfg, const Layout& l) {
  return m.register_module(layout::leaf(l.path), Impl(cfg, l));
}
template <typename Impl, typename Layout>
auto sub(torch::nn::Module& m, const Layout& l) {
  return m.register_module(layout::leaf(l.path), Impl(l));
}

}  // namespace

// ---------------------------------------------------------------- per-joint layers

JointLinearImpl::JointLinearImpl(const layout::JointLinear& l) {
  weight = add(*this, l.weight);
  bias = add(*this, l.bias);
}

Tensor JointLinearImpl::forward(const Tensor& x) {
  const int64_t j = weight.size(0), in = weight.size(1), out = weight.size(2);
  auto sizes = x.sizes().vec();
  const int64_t n = x.numel() / (j * in);
  Tensor xt = x.reshape({n, j, in}).transpose(0, 1);                   // [J, N, in]
  Tensor y = at::baddbmm(bias.unsqueeze(1), xt, weight).transpose(0, 1);  // [N, J, out]
  sizes.back() = out;
  return y.reshape(sizes);
}

Tensor JointLinearImpl::forward_subset(const Tensor& x, const Tensor& idx) {
  Tensor w = weight.index_select(0, idx), b = bias.index_select(0, idx);
  return at::baddbmm(b.unsqueeze(1), x.transpose(0, 1), w).transpose(0, 1);
}

JointBatchNormImpl::JointBatchNormImpl(const layout::JointBatchNorm& l) {
  gamma = add(*this, l.gamma);
  beta = add(*this, l.beta);
  running_mean = add(*this, l.running_mean);
  running_var = add(*this, l.running_var);
}

Tensor JointBatchNormImpl::forward_subset(const Tensor& x, const Tensor& idx) {
  // ref: torch.nn.BatchNorm1d (biased variance to normalise, unbiased in the running estimate,
  // momentum 0.1, eps 1e-5), one channel per (joint, feature).
  Tensor mean, var;
  if (is_training()) {
    mean = x.mean(0);
    var = (x - mean).pow(2).mean(0);
    at::NoGradGuard guard;
    const double n = static_cast<double>(x.size(0));
    Tensor unbiased = n > 1 ? var.detach() * (n / (n - 1)) : var.detach();
    running_mean.index_copy_(
        0, idx, running_mean.index_select(0, idx) * (1 - momentum) + mean.detach() * momentum);
    running_var.index_copy_(
        0, idx, running_var.index_select(0, idx) * (1 - momentum) + unbiased * momentum);
  } else {
    mean = running_mean.index_select(0, idx);
    var = running_var.index_select(0, idx);
  }
  return (x - mean) * at::rsqrt(var + eps) * gamma.index_select(0, idx) + beta.index_select(0, idx);
}

JointFcImpl::JointFcImpl(const layout::JointFc& l) {
  bn = register_module(layout::leaf(l.bn.path), JointBatchNorm(l.bn));
  lin = register_module(layout::leaf(l.lin.path), JointLinear(l.lin));
}

Tensor JointFcImpl::forward_subset(const Tensor& x, const Tensor& idx) {
  return at::relu(lin->forward_subset(bn->forward_subset(x, idx), idx));
}

Tensor JointFcImpl::forward_level(const Tensor& x, size_t level) {
  if (level < folded_w.size())
    return at::relu(at::baddbmm(folded_b[level], x.transpose(0, 1), folded_w[level]).transpose(0, 1));
  return forward_subset(x, TreeLevels::smpl().joints[level]);
}

void JointFcImpl::fold() {
  at::NoGradGuard g;
  folded_w.clear();
  folded_b.clear();
  for (const Tensor& idx : TreeLevels::smpl().joints) {
    Tensor scale = bn->gamma.index_select(0, idx) * at::rsqrt(bn->running_var.index_select(0, idx) + bn->eps);
    Tensor shift = bn->beta.index_select(0, idx) - bn->running_mean.index_select(0, idx) * scale;
    Tensor w = lin->weight.index_select(0, idx);  // [L, in, out]
    folded_w.push_back((scale.unsqueeze(-1) * w).contiguous());
    folded_b.push_back((lin->bias.index_select(0, idx).unsqueeze(1) + at::bmm(shift.unsqueeze(1), w)).contiguous());
  }
}

void JointFcImpl::unfold() {
  folded_w.clear();
  folded_b.clear();
}

const TreeLevels& TreeLevels::smpl() {
  static const TreeLevels tree = [] {
    const auto& sk = motion::smpl_skeleton();
    const auto levels = sk.levels();
    TreeLevels t;
    std::vector<int64_t> pos_in_level(kNumJoints, 0), order;
    for (const auto& lvl : levels) {
      for (size_t i = 0; i < lvl.size(); ++i) pos_in_level[lvl[i]] = static_cast<int64_t>(i);
    }
    for (size_t l = 0; l < levels.size(); ++l) {
      std::vector<int64_t> ids(levels[l].begin(), levels[l].end()), ppos;
      for (int j : levels[l]) {
        order.push_back(j);
        if (l > 0) ppos.push_back(pos_in_level[sk.parents[j]]);
      }
      t.joints.push_back(at::tensor(ids, i64()));
      t.parent_pos.push_back(l > 0 ? at::tensor(ppos, i64()) : Tensor());
    }
    std::vector<int64_t> inv(kNumJoints);
    for (size_t i = 0; i < order.size(); ++i) inv[order[i]] = static_cast<int64_t>(i);
    t.inverse = at::tensor(inv, i64());
    return t;
  }();
  return tree;
}

FkIkBlockImpl::FkIkBlockImpl(const layout::FkIkBlock& l) {
  fk = register_module(layout::leaf(l.fk.path), JointFc(l.fk));
  ik = register_module(layout::leaf(l.ik.path), JointFc(l.ik));
}

std::pair<Tensor, Tensor> FkIkBlockImpl::forward_both(const Tensor& x) {
  // ref: paper "Kinematic Propagation Module", Fig. 3; docs/DESIGN.md §5 (fusion = addition).
  const TreeLevels& tree = TreeLevels::smpl();
  const size_t levels = tree.joints.size();
  std::vector<Tensor> fks(levels), iks(levels);
  for (size_t l = 0; l < levels; ++l) {  // FK: root first, each child adds its parent's output
    Tensor in = x.index_select(1, tree.joints[l]);
    if (l > 0) in = in + fks[l - 1].index_select(1, tree.parent_pos[l]);
    fks[l] = fk->forward_level(in, l);
  }
  for (size_t l = levels; l-- > 0;) {  // IK: leaves first, each node adds its children's outputs
    Tensor in = fks[l];
    if (l + 1 < levels) in = in.index_add(1, tree.parent_pos[l + 1], iks[l + 1]);
    iks[l] = ik->forward_level(in, l);
  }
  return {at::cat(fks, 1).index_select(1, tree.inverse), at::cat(iks, 1).index_select(1, tree.inverse)};
}

Tensor FkIkBlockImpl::forward(const Tensor& x) { return forward_both(x).second; }

KpmImpl::KpmImpl(const layout::Kpm& l) {
  for (const auto& b : l.blocks) blocks.push_back(register_module(layout::leaf(b.path), FkIkBlock(b)));
}

Tensor KpmImpl::forward(const Tensor& x) {
  auto sizes = x.sizes();
  Tensor h = x.reshape({-1, kNumJoints, x.size(-1)});
  for (auto& b : blocks) h = b->forward(h);
  return h.reshape(sizes);
}

SkeletonGcnImpl::SkeletonGcnImpl(const layout::SkeletonGcn& l) {
  adjacency = add(*this, l.adjacency);
  for (const auto& layer : l.layers) layers.push_back(linear(*this, layer));
}

Tensor SkeletonGcnImpl::forward(const Tensor& x) {
  Tensor h = x;
  for (auto& l : layers) h = at::relu(l->forward(at::matmul(adjacency, h)));
  return h;
}

// ---------------------------------------------------------------- attention

RelativeBiasImpl::RelativeBiasImpl(const NetConfig& cfg, const layout::RelativeBias& l)
    : kind(cfg.attention), causal(l.causal), sigma(cfg.gaussian_sigma) {
  // ref: paper "Variants of Attention" (window 17, Gaussian sigma 4, learned mask); docs/DESIGN.md §5.
  const int64_t w = cfg.window, half = (w - 1) / 2;
  if (kind == Attention::kGlobal) {
    rmin = std::numeric_limits<int64_t>::min() / 4;
    rmax = causal ? 0 : std::numeric_limits<int64_t>::max() / 4;
    reach_back_ = -1;
  } else if (causal) {
    rmin = -(w - 1);
    rmax = 0;
    reach_back_ = w - 1;
  } else {
    rmin = -half;
    rmax = half;
    reach_back_ = half;
  }
  if (l.learned) learned = add(*this, *l.learned);  // [heads, rmax - rmin + 1]
}

Tensor RelativeBiasImpl::bias(int64_t q_pos0, int64_t tq, int64_t k_pos0, int64_t tk,
                              const at::TensorOptions& o) {
  if (memo_on_) {
    const std::array<int64_t, 3> key{tq, tk, q_pos0 - k_pos0};
    for (const auto& [k, b] : memo_)
      if (k == key) return b;
    memo_on_ = false;
    Tensor b = bias(q_pos0, tq, k_pos0, tk, o);
    memo_on_ = true;
    if (memo_.size() < 64) memo_.emplace_back(key, b);
    return b;
  }
  Tensor q = at::arange(q_pos0, q_pos0 + tq, i64());
  Tensor k = at::arange(k_pos0, k_pos0 + tk, i64());
  Tensor r = k.unsqueeze(0) - q.unsqueeze(1);  // relative offset key - query, [Tq, Tk]
  Tensor valid = (r >= rmin).logical_and(r <= rmax);
  Tensor b;
  switch (kind) {
    case Attention::kGlobal:
    case Attention::kLocal:
      b = at::zeros({1, tq, tk}, o);
      break;
    case Attention::kGaussian:  // additive Gaussian mask before the softmax
      b = (r.to(o.dtype()).pow(2) * (-0.5 / (sigma * sigma))).unsqueeze(0);
      break;
    case Attention::kLearned: {
      Tensor idx = (r - rmin).clamp(0, rmax - rmin).reshape({-1});
      b = learned.index_select(1, idx).reshape({learned.size(0), tq, tk});
      break;
    }
  }
  return b.masked_fill(valid.logical_not().unsqueeze(0), -std::numeric_limits<float>::infinity());
}

Tensor attend(const Tensor& q, const Tensor& k, const Tensor& v, const Tensor& bias,
              double dropout, bool training) {
  // ref: Vaswani et al. 2017 eq. 1, plus the additive relative bias.
  Tensor s = at::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(static_cast<double>(q.size(-1))));
  Tensor p = at::softmax(s + bias, -1);
  return at::matmul(drop(p, dropout, training), v);
}

MultiHeadAttentionImpl::MultiHeadAttentionImpl(const NetConfig& cfg, const layout::MultiHeadAttention& l)
    : heads(l.heads), dh(l.d / l.heads), dropout(cfg.dropout) {
  wq = linear(*this, l.wq);
  wk = linear(*this, l.wk);
  wv = linear(*this, l.wv);
  wo = linear(*this, l.wo);
  rel = register_module(layout::leaf(l.rel.path), RelativeBias(cfg, l.rel));
}

Tensor MultiHeadAttentionImpl::project_q(const Tensor& x) {
  return wq->forward(x).view({x.size(0), x.size(1), heads, dh}).transpose(1, 2);
}

std::pair<Tensor, Tensor> MultiHeadAttentionImpl::project_kv(const Tensor& x) {
  auto split = [&](const Tensor& y) { return y.view({x.size(0), x.size(1), heads, dh}).transpose(1, 2); };
  return {split(wk->forward(x)), split(wv->forward(x))};
}

Tensor MultiHeadAttentionImpl::attend_out(const Tensor& q, const Tensor& k, const Tensor& v,
                                          int64_t q_pos0, int64_t k_pos0) {
  Tensor b = rel->bias(q_pos0, q.size(2), k_pos0, k.size(2), q.options());
  Tensor o = attend(q, k, v, b, dropout, is_training());  // [B, H, Tq, dh]
  return wo->forward(o.transpose(1, 2).reshape({q.size(0), q.size(2), heads * dh}));
}

Tensor MultiHeadAttentionImpl::forward(const Tensor& xq, const Tensor& xkv, int64_t q_pos0,
                                       int64_t k_pos0) {
  auto kv = project_kv(xkv);
  return attend_out(project_q(xq), kv.first, kv.second, q_pos0, k_pos0);
}

StructuredAttentionImpl::StructuredAttentionImpl(const NetConfig& cfg, const layout::StructuredAttention& l)
    : features(l.features), kv_dim(l.kv_dim), self_attention(l.self), dropout(cfg.dropout) {
  wq = register_module(layout::leaf(l.wq.path), JointLinear(l.wq));
  wk = add(*this, l.wk);
  wv = add(*this, l.wv);
  bk = add(*this, l.bk);
  bv = add(*this, l.bv);
  rel = register_module(layout::leaf(l.rel.path), RelativeBias(cfg, l.rel));
}

Tensor StructuredAttentionImpl::project_q(const Tensor& x) {
  return wq->forward(x).permute({0, 2, 1, 3});
}

std::pair<Tensor, Tensor> StructuredAttentionImpl::project_kv(const Tensor& m) {
  const int64_t b = m.size(0), t = m.size(1), j = kNumJoints, f = features;
  auto proj = [&](const Tensor& w, const Tensor& bias) {
    if (self_attention) {  // m [B, T, J, F]: per-joint F -> F, batched over joints
      Tensor x = m.reshape({b * t, j, kv_dim}).transpose(0, 1);         // [J, BT, F]
      Tensor y = at::baddbmm(bias.unsqueeze(1), x, w);                   // [J, BT, F]
      return y.view({j, b, t, f}).permute({1, 0, 2, 3});                 // [B, J, T, F]
    }
    // SMAM: m [B, T, d]; the 24 parallel d -> F linears as one [d, J*F] matmul.
    Tensor y = at::addmm(bias.reshape({j * f}), m.reshape({b * t, kv_dim}),
                         w.permute({1, 0, 2}).reshape({kv_dim, j * f}));  // [BT, J*F]
    return y.view({b, t, j, f}).permute({0, 2, 1, 3});                   // [B, J, T, F]
  };
  return {proj(wk, bk), proj(wv, bv)};
}

Tensor StructuredAttentionImpl::attend_out(const Tensor& q, const Tensor& k, const Tensor& v,
                                           int64_t q_pos0, int64_t k_pos0) {
  Tensor b = rel->bias(q_pos0, q.size(2), k_pos0, k.size(2), q.options());
  return attend(q, k, v, b, dropout, is_training()).permute({0, 2, 1, 3});  // [B, Tq, J, F]
}

JointLayerNormImpl::JointLayerNormImpl(const layout::JointLayerNorm& l) : features(l.features) {
  gamma = add(*this, l.gamma);
  beta = add(*this, l.beta);
}

Tensor JointLayerNormImpl::forward(const Tensor& x) {
  return at::layer_norm(x, {features}, {}, {}, 1e-5) * gamma + beta;
}

// ---------------------------------------------------------------- layers

EncoderLayerImpl::EncoderLayerImpl(const NetConfig& cfg, const layout::EncoderLayer& l) : dropout(cfg.dropout) {
  attn = register_module(layout::leaf(l.attn.path), MultiHeadAttention(cfg, l.attn));
  ff1 = linear(*this, l.ff1);
  ff2 = linear(*this, l.ff2);
  ln1 = layer_norm(*this, l.ln1);
  ln2 = layer_norm(*this, l.ln2);
}

Tensor EncoderLayerImpl::forward(const Tensor& x) {
  // ref: Vaswani et al. 2017 §3.1 (post-norm residual sublayers).
  const bool tr = is_training();
  Tensor h = ln1->forward(x + drop(attn->forward(x, x), dropout, tr));
  Tensor f = ff2->forward(drop(at::relu(ff1->forward(h)), dropout, tr));
  return ln2->forward(h + drop(f, dropout, tr));
}

DecoderLayerImpl::DecoderLayerImpl(const NetConfig& cfg, const layout::DecoderLayer& l)
    : structured(l.structured()), dropout(cfg.dropout) {
  if (structured) {
    s_self = sub<StructuredAttention>(*this, cfg, *l.s_self);
    s_cross = sub<StructuredAttention>(*this, cfg, *l.s_cross);
    if (l.kpm) kpm = sub<Kpm>(*this, *l.kpm);
    if (l.gcn) gcn = sub<SkeletonGcn>(*this, *l.gcn);
    jln1 = sub<JointLayerNorm>(*this, *l.jln1);
    jln2 = sub<JointLayerNorm>(*this, *l.jln2);
    jln3 = sub<JointLayerNorm>(*this, *l.jln3);
    self_reach = s_self->rel->reach_back();
    cross_reach = s_cross->rel->reach_back();
  } else {
    m_self = sub<MultiHeadAttention>(*this, cfg, *l.m_self);
    m_cross = sub<MultiHeadAttention>(*this, cfg, *l.m_cross);
    ff1 = linear(*this, *l.ff1);
    ff2 = linear(*this, *l.ff2);
    ln1 = layer_norm(*this, *l.ln1);
    ln2 = layer_norm(*this, *l.ln2);
    ln3 = layer_norm(*this, *l.ln3);
    self_reach = m_self->rel->reach_back();
    cross_reach = m_cross->rel->reach_back();
  }
}

Tensor DecoderLayerImpl::feed_forward(const Tensor& x) {
  if (kpm) return kpm->forward(x);
  if (gcn) return gcn->forward(x);
  return ff2->forward(drop(at::relu(ff1->forward(x)), dropout, is_training()));
}

Tensor DecoderLayerImpl::forward(const Tensor& x, const Tensor& mem) {
  const bool tr = is_training();
  Tensor h;
  if (structured) {
    auto kv = s_self->project_kv(x);
    h = jln1->forward(x + drop(s_self->attend_out(s_self->project_q(x), kv.first, kv.second, 0, 0), dropout, tr));
    auto ckv = s_cross->project_kv(mem);
    h = jln2->forward(h + drop(s_cross->attend_out(s_cross->project_q(h), ckv.first, ckv.second, 0, 0), dropout, tr));
    return jln3->forward(h + drop(feed_forward(h), dropout, tr));
  }
  h = ln1->forward(x + drop(m_self->forward(x, x), dropout, tr));
  h = ln2->forward(h + drop(m_cross->forward(h, mem), dropout, tr));
  return ln3->forward(h + drop(feed_forward(h), dropout, tr));
}

void DecoderLayerImpl::set_memory(LayerCache& c, const Tensor& mem, int64_t mem_pos0) {
  auto kv = structured ? s_cross->project_kv(mem) : m_cross->project_kv(mem);
  c.ck = kv.first;
  c.cv = kv.second;
  c.mem_pos0 = mem_pos0;
}

Tensor DecoderLayerImpl::step(const Tensor& x, int64_t t, LayerCache& c) {
  // Self-attention: append this step's K, V and keep only what the window can still see.
  auto kv = structured ? s_self->project_kv(x) : m_self->project_kv(x);
  c.k = c.k.defined() ? at::cat({c.k, kv.first}, 2) : kv.first;
  c.v = c.v.defined() ? at::cat({c.v, kv.second}, 2) : kv.second;
  if (self_reach >= 0 && c.k.size(2) > self_reach + 1) {
    c.k = c.k.narrow(2, c.k.size(2) - (self_reach + 1), self_reach + 1).contiguous();
    c.v = c.v.narrow(2, c.v.size(2) - (self_reach + 1), self_reach + 1).contiguous();
  }
  const int64_t k0 = t - c.k.size(2) + 1;
  // Cross-attention: the slice of the chunk's encoder K, V that step t's window covers.
  const int64_t mem_end = c.mem_pos0 + c.ck.size(2);
  int64_t lo = c.mem_pos0, hi = mem_end;
  if (cross_reach >= 0) {
    lo = std::max(lo, t - cross_reach);
    hi = std::min(hi, t + cross_reach + 1);
  }
  if (hi <= lo) throw internal_error("decoder step ", t, " has no encoder output in its window");
  Tensor ck = c.ck.narrow(2, lo - c.mem_pos0, hi - lo), cv = c.cv.narrow(2, lo - c.mem_pos0, hi - lo);
  const bool tr = is_training();
  Tensor h;
  if (structured) {
    h = jln1->forward(x + drop(s_self->attend_out(s_self->project_q(x), c.k, c.v, t, k0), dropout, tr));
    h = jln2->forward(h + drop(s_cross->attend_out(s_cross->project_q(h), ck, cv, t, lo), dropout, tr));
    return jln3->forward(h + drop(feed_forward(h), dropout, tr));
  }
  h = ln1->forward(x + drop(m_self->attend_out(m_self->project_q(x), c.k, c.v, t, k0), dropout, tr));
  h = ln2->forward(h + drop(m_cross->attend_out(m_cross->project_q(h), ck, cv, t, lo), dropout, tr));
  return ln3->forward(h + drop(feed_forward(h), dropout, tr));
}

// ---------------------------------------------------------------- DanTrans

Tensor shift_right(const Tensor& targets) {
  const int64_t t = targets.size(1);
  Tensor zero = at::zeros_like(targets.narrow(1, 0, 1));
  return t <= 1 ? zero.expand_as(targets).contiguous()
                : at::cat({zero, targets.narrow(1, 0, t - 1)}, 1);
}

DanTransImpl::DanTransImpl(const NetConfig& cfg) : cfg_(cfg) {
  cfg_.validate("DanTrans");
  const layout::Net l = layout::net(cfg_);
  in_proj = linear(*this, l.in_proj);
  for (const auto& e : l.enc) enc.push_back(sub<EncoderLayer>(*this, cfg_, e));
  if (l.embed_lin) embed_lin = linear(*this, *l.embed_lin);
  if (l.lift) lift = sub<JointLinear>(*this, *l.lift);
  if (l.embed_kpm) embed_kpm = sub<Kpm>(*this, *l.embed_kpm);
  if (l.embed_gcn) embed_gcn = sub<SkeletonGcn>(*this, *l.embed_gcn);
  for (const auto& d : l.dec) dec.push_back(sub<DecoderLayer>(*this, cfg_, d));
  if (l.lin_head) lin_head = linear(*this, *l.lin_head);
  if (l.head) head = sub<JointLinear>(*this, *l.head);
  if (l.root_head) root_head = linear(*this, *l.root_head);
}

Tensor DanTransImpl::decoder_input(const Tensor& prev, const Tensor& key_poses) const {
  const int64_t b = prev.size(0), t = prev.size(1);
  if (prev.dim() != 3 || prev.size(2) != cfg_.output_dim())
    throw internal_error("decoder_input: previous outputs must be [B, T, ", cfg_.output_dim(), "]");
  if (cfg_.task != Task::kCurves) return prev.reshape({b, t, kNumJoints, kKeyPosePerJoint});
  if (!key_poses.defined() || key_poses.dim() != 3 || key_poses.size(0) != b ||
      key_poses.size(1) != t + 1 || key_poses.size(2) != kKeyPoseDim)
    throw internal_error("decoder_input: stage 2 needs key poses [B, T+1, 168]");
  Tensor root = prev.narrow(2, 0, kRootExtraParams);
  Tensor joints = prev.narrow(2, kRootExtraParams, kNumJoints * kCurveParamsPerJoint)
                      .reshape({b, t, kNumJoints, kCurveParamsPerJoint});
  Tensor root_pad = at::cat({root.unsqueeze(2), at::zeros({b, t, kNumJoints - 1, kRootExtraParams}, prev.options())}, 2);
  Tensor kp0 = key_poses.narrow(1, 0, t).reshape({b, t, kNumJoints, kKeyPosePerJoint});
  Tensor kp1 = key_poses.narrow(1, 1, t).reshape({b, t, kNumJoints, kKeyPosePerJoint});
  return at::cat({joints, root_pad, kp0, kp1}, 3);
}

Tensor DanTransImpl::encode(const Tensor& features) {
  if (features.dim() != 3 || features.size(2) != cfg_.input_dim)
    throw internal_error("encode: features must be [B, T, ", cfg_.input_dim, "]");
  Tensor x = in_proj->forward(features);
  for (auto& l : enc) x = l->forward(x);
  return x;
}

Tensor DanTransImpl::encode_range(const Tensor& features, int64_t lo, int64_t hi) {
  const int64_t t = features.size(1);
  const int64_t half = cfg_.half_window();
  if (half < 0) return encode(features).narrow(1, lo, hi - lo);
  const int64_t ctx = half * static_cast<int64_t>(enc.size());  // receptive field of the stack
  const int64_t a = std::max<int64_t>(0, lo - ctx), b = std::min<int64_t>(t, hi + ctx);
  return encode(features.narrow(1, a, b - a)).narrow(1, lo - a, hi - lo);
}

Tensor DanTransImpl::embed(const Tensor& dec_in, const Tensor& z) {
  const int64_t b = dec_in.size(0), t = dec_in.size(1);
  Tensor in = dec_in;
  if (cfg_.noise_dim > 0) {
    if (!z.defined() || z.dim() != 2 || z.size(0) != b || z.size(1) != cfg_.noise_dim)
      throw internal_error("embed: z must be [B, ", cfg_.noise_dim, "]");
    in = at::cat({dec_in, z.view({b, 1, 1, cfg_.noise_dim}).expand({b, t, kNumJoints, cfg_.noise_dim})}, 3);
  }
  if (embed_lin) return at::relu(embed_lin->forward(in.reshape({b, t, -1})));
  Tensor h = lift->forward(in);
  return embed_kpm ? embed_kpm->forward(h) : embed_gcn->forward(h);
}

Tensor DanTransImpl::output_head(const Tensor& x) {
  if (lin_head) return lin_head->forward(x);
  const int64_t b = x.size(0), t = x.size(1);
  Tensor y = head->forward(x).reshape({b, t, -1});
  if (root_head) return at::cat({root_head->forward(x.select(2, 0)), y}, 2);
  return y;
}

Tensor DanTransImpl::forward(const Tensor& features, const Tensor& dec_in, const Tensor& z) {
  Tensor mem = encode(features);
  if (dec_in.size(1) != mem.size(1))
    throw internal_error("forward: ", dec_in.size(1), " decoder steps for ", mem.size(1), " encoder steps");
  Tensor h = embed(dec_in, z);
  for (auto& l : dec) h = l->forward(h, mem);
  return output_head(h);
}

void DanTransImpl::set_inference_mode(bool on) {
  for (auto& m : modules(true)) {
    if (auto* fc = dynamic_cast<JointFcImpl*>(m.get())) on ? fc->fold() : fc->unfold();
    if (auto* rb = dynamic_cast<RelativeBiasImpl*>(m.get())) rb->set_memo(on);
  }
}

Tensor DanTransImpl::generate(const Tensor& features, const Tensor& z, const Tensor& key_poses,
                              int64_t chunk) {
  at::NoGradGuard no_grad;
  if (is_training()) return generate_impl(features, z, key_poses, chunk);
  set_inference_mode(true);
  struct Off {
    DanTransImpl* self;
    ~Off() { self->set_inference_mode(false); }
  } off{this};
  return generate_impl(features, z, key_poses, chunk);
}

Tensor DanTransImpl::generate_impl(const Tensor& features, const Tensor& z, const Tensor& key_poses,
                                   int64_t chunk) {
  const int64_t b = features.size(0), t = features.size(1);
  if (t == 0) return at::zeros({b, 0, cfg_.output_dim()}, features.options());
  chunk = std::max<int64_t>(1, chunk);
  std::vector<LayerCache> caches(dec.size());
  const int64_t reach = dec.front()->cross_reach;
  Tensor mem_all;
  if (reach < 0) mem_all = encode(features);  // global attention: the whole song, O(T^2)
  std::vector<Tensor> outs;
  outs.reserve(t);
  Tensor prev = at::zeros({b, 1, cfg_.output_dim()}, features.options());
  for (int64_t a = 0; a < t; a += chunk) {
    const int64_t e = std::min(t, a + chunk);
    const int64_t mlo = reach < 0 ? 0 : std::max<int64_t>(0, a - reach);
    const int64_t mhi = reach < 0 ? t : std::min<int64_t>(t, e + reach);
    Tensor mem = reach < 0 ? mem_all : encode_range(features, mlo, mhi);
    for (size_t l = 0; l < dec.size(); ++l) dec[l]->set_memory(caches[l], mem, mlo);
    // The per-step ops are tiny: intra-op threads only add fork/join waits (6x slower on a
    // loaded 2-core machine, measured), so the step loop runs on one thread.
    const int threads = at::get_num_threads();
    if (threads > 1) at::set_num_threads(1);
    struct Restore {
      int n;
      ~Restore() {
        if (n > 1) at::set_num_threads(n);
      }
    } restore{threads};
    for (int64_t s = a; s < e; ++s) {
      Tensor din = decoder_input(prev, cfg_.task == Task::kCurves ? key_poses.narrow(1, s, 2) : Tensor());
      Tensor h = embed(din, z);
      for (size_t l = 0; l < dec.size(); ++l) h = dec[l]->step(h, s, caches[l]);
      Tensor out = output_head(h);
      if (cfg_.feedback) prev = out;  // else the next step's input stays zero (config.h feedback)
      outs.push_back(out);
    }
  }
  return at::cat(outs, 1);
}

int64_t parameter_count(const torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

int64_t DanTransImpl::parameter_count() const { return nn::parameter_count(*this); }

DiscriminatorImpl::DiscriminatorImpl(const NetConfig& cfg) {
  const layout::Discriminator l = layout::discriminator(cfg);
  m1 = linear(*this, l.m1);
  m2 = linear(*this, l.m2);
  m3 = linear(*this, l.m3);
  p1 = linear(*this, l.p1);
  p2 = linear(*this, l.p2);
  p3 = linear(*this, l.p3);
  cls = linear(*this, l.cls);
}

Tensor DiscriminatorImpl::forward(const Tensor& features, const Tensor& outputs) {
  auto act = [](const Tensor& x) { return at::leaky_relu(x, 0.2); };
  Tensor a = act(m3->forward(act(m2->forward(act(m1->forward(features))))));
  // Each step's output with its change from the previous step (0 at the first), so that the
  // critic can tell a dance from a statue or from flailing: per step alone it cannot.
  const Tensor prev = at::cat({outputs.narrow(1, 0, 1), outputs.narrow(1, 0, outputs.size(1) - 1)}, 1);
  Tensor p = act(p3->forward(act(p2->forward(act(p1->forward(at::cat({outputs, outputs - prev}, -1)))))));
  return cls->forward(at::cat({a, p}, -1)).squeeze(-1).mean(1);  // [B]
}

Tensor noise_for_seed(std::uint64_t seed, int dim) {
  return at::tensor(noise_values(seed, dim)).reshape({1, dim});
}

}  // namespace df::nn

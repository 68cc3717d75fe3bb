// Torch-free DanTrans inference (runtime.h). Every block below names the nn/dantrans.cpp module
// whose eval-mode forward it reproduces; the references are the ones given there.
#include "model/runtime.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/arena.h"
#include "base/error.h"
#include "base/parallel.h"
#include "model/layout.h"
#include "motion/skeleton.h"

namespace df::model {

namespace {

constexpr int J = kNumJoints;
// Fewer encoder rows than this per worker are not worth a thread (Decoder::set_memory).
constexpr std::int64_t kMinRowsPerWorker = 16;

// y[0..n) += a * w[0..n)
inline void axpy(float a, const float* __restrict w, float* __restrict y, int n) {
  for (int k = 0; k < n; ++k) y[k] += a * w[k];
}

inline float dot(const float* __restrict a, const float* __restrict b, int n) {
  float s = 0;
  for (int k = 0; k < n; ++k) s += a[k] * b[k];
  return s;
}

// The tensors of one network in a model: layout names under the network's prefix. What the
// runtime uses as stored is read in place when the file's storage is kept (a mapped file: no
// copy, no fresh page to fault in and zero, docs/PERFORMANCE.md "Model load"), else copied to
// `arena`; what it derives (transposed, folded) always goes to `arena`.
struct Source {
  const ModelView& file;
  std::string prefix;
  FloatArena& arena;
  bool in_place = false;  // file.storage() is held by the runtime
  const TensorView& tensor(const TensorSpec& spec) const {
    const TensorView* t = file.find(prefix + spec.name);
    if (!t) throw internal_error("runtime: model file has no tensor ", prefix, spec.name, " (not validated?)");
    return *t;
  }
  std::span<const float> values(const TensorSpec& spec) const { return tensor(spec).values; }
  // The values as stored, for as long as the runtime lives.
  std::span<const float> own(const TensorSpec& spec) const { return own(values(spec)); }
  std::span<const float> own(std::span<const float> v) const {
    return in_place ? v : std::span<const float>(arena.copy(v));
  }
  // A stored tensor the runtime has derived its own copy of (NetRuntime::release_derived).
  std::vector<std::span<const float>>* derived_from = nullptr;
  void derived(const TensorSpec& spec) const {
    if (file.mapped() && derived_from) derived_from->push_back(values(spec));
  }
};

// torch::nn::Linear(in, out): y = x W^T + b. Stored transposed, [in][out], so that a row is
// accumulated with contiguous axpy loops.
struct Dense {
  int in = 0, out = 0;
  std::span<const float> wt, b;
  void load(const Source& src, const layout::Linear& l) {
    const auto w = src.values(l.weight);
    out = l.out;
    in = l.in;
    const std::span<float> t = src.arena.take(static_cast<size_t>(in) * out);
    for (int o = 0; o < out; ++o)
      for (int i = 0; i < in; ++i) t[static_cast<size_t>(i) * out + o] = w[static_cast<size_t>(o) * in + i];
    wt = t;
    b = src.own(l.bias);
    src.derived(l.weight);
  }
  void apply(const float* x, float* y) const {
    std::copy(b.begin(), b.end(), y);
    for (int i = 0; i < in; ++i) axpy(x[i], wt.data() + static_cast<size_t>(i) * out, y, out);
  }
  void apply_rows(const float* x, std::int64_t n, float* y) const {
    for (std::int64_t r = 0; r < n; ++r) apply(x + r * in, y + r * out);
  }
};

// JointLinear / a per-joint [J, in, out] weight with a [J, out] bias: y_j = x_j W_j + b_j.
struct JointDense {
  int in = 0, out = 0;
  std::span<const float> w, b;
  void load(std::span<const float> weight, std::span<const float> bias, int in_, int out_) {
    in = in_;
    out = out_;
    w = weight;
    b = bias;
  }
  void load(const Source& src, const layout::JointLinear& l) { load(src.own(l.weight), src.own(l.bias), l.in, l.out); }
  void apply(int j, const float* x, float* y) const {
    const float* bj = b.data() + static_cast<size_t>(j) * out;
    std::copy(bj, bj + out, y);
    const float* wj = w.data() + static_cast<size_t>(j) * in * out;
    for (int i = 0; i < in; ++i) axpy(x[i], wj + static_cast<size_t>(i) * out, y, out);
  }
  void apply_all(const float* x, float* y) const {
    for (int j = 0; j < J; ++j) apply(j, x + static_cast<size_t>(j) * in, y + static_cast<size_t>(j) * out);
  }
};

// ref: torch.nn.LayerNorm (biased variance, eps 1e-5), then per-channel affine.
void layer_norm(float* x, int n, const float* gamma, const float* beta) {
  double m = 0;
  for (int k = 0; k < n; ++k) m += x[k];
  m /= n;
  double v = 0;
  for (int k = 0; k < n; ++k) v += (x[k] - m) * (x[k] - m);
  v /= n;
  const double inv = 1.0 / std::sqrt(v + 1e-5);
  for (int k = 0; k < n; ++k) x[k] = static_cast<float>((x[k] - m) * inv) * gamma[k] + beta[k];
}

struct LayerNormW {
  std::span<const float> g, b;
  void load(const Source& src, const layout::LayerNorm& l) {
    g = src.own(l.weight);
    b = src.own(l.bias);
  }
  void load(const Source& src, const layout::JointLayerNorm& l) {
    g = src.own(l.gamma);
    b = src.own(l.beta);
  }
  // One vector of n (= g.size()) values, or J blocks of n / J (JointLayerNorm).
  void apply(float* x) const { layer_norm(x, static_cast<int>(g.size()), g.data(), b.data()); }
  void apply_joints(float* x, int f) const {
    for (int j = 0; j < J; ++j) layer_norm(x + j * f, f, g.data() + j * f, b.data() + j * f);
  }
};

// RelativeBias (Table 3's masks): the valid offsets r = key - query and the additive bias per
// head and offset; `global` = every offset valid, bias 0.
struct RelBias {
  bool global = false;
  std::int64_t rmin = 0, rmax = 0;
  int heads = 1;
  std::span<const float> table;  // [heads][rmax - rmin + 1]
  void init(const NetConfig& cfg, const Source& src, const layout::RelativeBias& l) {
    heads = l.heads;
    const bool causal = l.causal;
    const std::int64_t w = cfg.window, half = (w - 1) / 2;
    if (cfg.attention == Attention::kGlobal) {
      global = true;
      rmin = std::numeric_limits<std::int64_t>::min() / 4;
      rmax = causal ? 0 : std::numeric_limits<std::int64_t>::max() / 4;
      return;
    }
    rmin = causal ? -(w - 1) : -half;
    rmax = causal ? 0 : half;
    const std::int64_t span = rmax - rmin + 1;
    const std::span<float> t = src.arena.take(static_cast<size_t>(heads * span));  // zeros
    table = t;
    if (cfg.attention == Attention::kGaussian) {
      // ref: paper "Variants of Attention": -r^2 / (2 sigma^2) before the softmax.
      const auto c = static_cast<float>(-0.5 / (cfg.gaussian_sigma * cfg.gaussian_sigma));
      for (int hh = 0; hh < heads; ++hh)
        for (std::int64_t r = rmin; r <= rmax; ++r)
          t[static_cast<size_t>(hh * span + (r - rmin))] = static_cast<float>(r * r) * c;
    } else if (cfg.attention == Attention::kLearned) {
      table = src.own(*l.learned);
    }
  }
  float at(int h, std::int64_t r) const {
    return global ? 0.f : table[static_cast<size_t>(h * (rmax - rmin + 1) + (r - rmin))];
  }
  // Keys [lo, hi) that query position t sees among positions [a, b).
  void range(std::int64_t t, std::int64_t a, std::int64_t b, std::int64_t* lo, std::int64_t* hi) const {
    *lo = global ? a : std::max(a, t + rmin);
    *hi = global ? std::min(b, rmax == 0 ? t + 1 : b) : std::min(b, t + rmax + 1);
  }
};

// softmax(q . k_p / sqrt(dh) + bias(p - t)) over positions p in [lo, hi); keys / values of
// position p at key(p), val(p). ref: Vaswani et al. 2017 eq. 1 plus the relative bias.
template <typename KeyAt, typename ValAt>
void attend(const float* q, int dh, std::int64_t t, std::int64_t lo, std::int64_t hi, const RelBias& rel, int head,
            KeyAt key, ValAt val, std::vector<float>& scores, float* out) {
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dh)));
  const std::int64_t n = hi - lo;
  scores.resize(static_cast<size_t>(n));
  float mx = -std::numeric_limits<float>::infinity();
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int64_t p = lo + i;
    scores[i] = dot(q, key(p), dh) * scale + rel.at(head, p - t);
    mx = std::max(mx, scores[i]);
  }
  double sum = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    scores[i] = std::exp(scores[i] - mx);
    sum += scores[i];
  }
  std::fill(out, out + dh, 0.f);
  const auto inv = static_cast<float>(1.0 / sum);
  for (std::int64_t i = 0; i < n; ++i) axpy(scores[i] * inv, val(lo + i), out, dh);
}

// JointFc with its BatchNorm folded in (JointFcImpl::fold): relu(x W'_j + b'_j).
JointDense folded_fc(const Source& src, const layout::JointFc& l) {
  const auto w = src.values(l.lin.weight);
  const int in = l.lin.in, out = l.lin.out;
  const auto gamma = src.values(l.bn.gamma);
  const auto beta = src.values(l.bn.beta);
  const auto mean = src.values(l.bn.running_mean);
  const auto var = src.values(l.bn.running_var);
  const std::span<float> wf = src.arena.take(w.size()), bf = src.arena.copy(src.values(l.lin.bias));
  for (int j = 0; j < J; ++j)
    for (int i = 0; i < in; ++i) {
      const size_t c = static_cast<size_t>(j) * in + i;
      // ref: torch.nn.BatchNorm1d eval: (x - mean) / sqrt(var + 1e-5) * gamma + beta.
      const float scale = gamma[c] / std::sqrt(var[c] + 1e-5f);
      const float shift = beta[c] - mean[c] * scale;
      const float* wr = w.data() + c * out;
      float* wo = wf.data() + c * out;
      for (int o = 0; o < out; ++o) {
        wo[o] = scale * wr[o];
        bf[static_cast<size_t>(j) * out + o] += shift * wr[o];
      }
    }
  src.derived(l.lin.weight);
  JointDense d;
  d.load(wf, bf, in, out);
  return d;
}

// The skeleton in an order where every parent precedes its children (levels of the tree).
const std::vector<int>& topo_order() {
  static const std::vector<int> order = [] {
    std::vector<int> o;
    for (const auto& lvl : motion::smpl_skeleton().levels()) o.insert(o.end(), lvl.begin(), lvl.end());
    return o;
  }();
  return order;
}

// Kpm: FK-IK blocks (paper Fig. 3): FK root first, child = FC(x_child + FK_parent); IK leaves
// first, node = FC(FK_node + sum of the children's IK).
struct KpmRt {
  struct Block {
    JointDense fk, ik;
  };
  std::vector<Block> blocks;
  int f = 0;
  void load(const Source& src, const layout::Kpm& l, int features) {
    f = features;
    for (const auto& b : l.blocks) blocks.push_back({folded_fc(src, b.fk), folded_fc(src, b.ik)});
  }
  void apply(float* x, std::vector<float>& fk, std::vector<float>& in) const {
    const auto& sk = motion::smpl_skeleton();
    const auto& order = topo_order();
    fk.resize(static_cast<size_t>(J) * f);
    in.resize(static_cast<size_t>(f));
    for (const Block& blk : blocks) {
      for (int j : order) {
        const float* xj = x + j * f;
        std::copy(xj, xj + f, in.begin());
        if (sk.parents[j] != motion::kNoParent) axpy(1.f, fk.data() + sk.parents[j] * f, in.data(), f);
        blk.fk.apply(j, in.data(), fk.data() + j * f);
        for (int k = 0; k < f; ++k) fk[j * f + k] = std::max(fk[j * f + k], 0.f);
      }
      // IK writes into x (the block's output); children are done before their parent.
      for (auto it = order.rbegin(); it != order.rend(); ++it) {
        const int j = *it;
        std::copy(fk.begin() + j * f, fk.begin() + (j + 1) * f, in.begin());
        for (int c = 0; c < J; ++c)
          if (sk.parents[c] == j) axpy(1.f, x + c * f, in.data(), f);
        blk.ik.apply(j, in.data(), x + j * f);
        for (int k = 0; k < f; ++k) x[j * f + k] = std::max(x[j * f + k], 0.f);
      }
    }
  }
};

// SkeletonGcn: H' = ReLU(A_hat H W + b) per layer. ref: Kipf & Welling 2017 eq. 2.
struct GcnRt {
  std::span<const float> adj;
  std::vector<Dense> layers;
  int f = 0;
  void load(const Source& src, const layout::SkeletonGcn& l, int features) {
    f = features;
    adj = src.own(l.adjacency);
    for (const auto& layer : l.layers) {
      layers.emplace_back();
      layers.back().load(src, layer);
    }
  }
  void apply(float* x, std::vector<float>& m) const {
    m.resize(static_cast<size_t>(J) * f);
    for (const Dense& l : layers) {
      std::fill(m.begin(), m.end(), 0.f);
      for (int i = 0; i < J; ++i)
        for (int k = 0; k < J; ++k)
          if (adj[i * J + k] != 0.f) axpy(adj[i * J + k], x + k * f, m.data() + i * f, f);
      for (int i = 0; i < J; ++i) {
        l.apply(m.data() + i * f, x + i * f);
        for (int k = 0; k < f; ++k) x[i * f + k] = std::max(x[i * f + k], 0.f);
      }
    }
  }
};

// MultiHeadAttention's weights (encoder, kLinear decoder).
struct MhaRt {
  Dense wq, wk, wv, wo;
  RelBias rel;
  int heads = 1, dh = 1;
  void load(const NetConfig& cfg, const Source& src, const layout::MultiHeadAttention& l) {
    wq.load(src, l.wq);
    wk.load(src, l.wk);
    wv.load(src, l.wv);
    wo.load(src, l.wo);
    rel.init(cfg, src, l.rel);
    heads = l.heads;
    dh = l.d / l.heads;
  }
};

// StructuredAttention's weights: per-joint query linear, per-joint [J, in, F] key / value
// (in = F for the self-attention, kv_dim for the SMAM cross-attention), used as stored.
struct StructRt {
  JointDense wq, wk, wv;
  RelBias rel;
  int kv_dim = 0, f = 0;
  void load(const NetConfig& cfg, const Source& src, const layout::StructuredAttention& l) {
    f = l.features;
    kv_dim = l.kv_dim;
    wq.load(src, l.wq);
    const auto bk = src.own(l.bk), bv = src.own(l.bv);
    if (!l.self && kv_dim != cfg.d_model)  // project_memory reads rows of kv_dim = d values
      throw internal_error("runtime: SMAM kv_dim ", kv_dim, " != d_model ", cfg.d_model);
    wk.load(src.own(l.wk), bk, kv_dim, f);
    wv.load(src.own(l.wv), bv, kv_dim, f);
    rel.init(cfg, src, l.rel);
  }
  // SMAM keys / values of n encoder output rows m [n][kv_dim] -> k, v [n][J * F]: every
  // joint's projection of each row. A block of rows per pass over a joint's weights (each read
  // once per block, not once per row); every output the same sum in the same order as
  // JointDense::apply's.
  static constexpr int kRowsPerPass = 8;
  void project_memory(const float* m, int n, float* k, float* v) const {
    const int width = J * f;
    for (int r0 = 0; r0 < n; r0 += kRowsPerPass) {
      const int rows = std::min(kRowsPerPass, n - r0);
      for (int j = 0; j < J; ++j) {
        const size_t off = static_cast<size_t>(j) * f;
        for (int r = 0; r < rows; ++r) {
          std::copy(wk.b.begin() + off, wk.b.begin() + off + f, k + static_cast<size_t>(r0 + r) * width + off);
          std::copy(wv.b.begin() + off, wv.b.begin() + off + f, v + static_cast<size_t>(r0 + r) * width + off);
        }
        const float* kj = wk.w.data() + static_cast<size_t>(j) * kv_dim * f;
        const float* vj = wv.w.data() + static_cast<size_t>(j) * kv_dim * f;
        for (int i = 0; i < kv_dim; ++i)
          for (int r = 0; r < rows; ++r) {
            const float x = m[static_cast<size_t>(r0 + r) * kv_dim + i];
            axpy(x, kj + static_cast<size_t>(i) * f, k + static_cast<size_t>(r0 + r) * width + off, f);
            axpy(x, vj + static_cast<size_t>(i) * f, v + static_cast<size_t>(r0 + r) * width + off, f);
          }
      }
    }
  }
};

struct DecoderLayerRt {
  bool structured = true;
  // structured (kKpm, kGnn)
  StructRt s_self, s_cross;
  KpmRt kpm;
  GcnRt gcn;
  bool has_kpm = false;
  LayerNormW ln1, ln2, ln3;
  // kLinear
  MhaRt m_self, m_cross;
  Dense ff1, ff2;
  const RelBias& self_rel() const { return structured ? s_self.rel : m_self.rel; }
  const RelBias& cross_rel() const { return structured ? s_cross.rel : m_cross.rel; }
};

}  // namespace

struct NetRuntime::Impl {
  // Every weight below is a span into the model file's storage (kept here) or into the arena
  // (huge pages: base/arena.h).
  std::shared_ptr<const void> storage;
  std::unique_ptr<FloatArena> arena;
  std::vector<std::span<const float>> derived;  // mapped stored tensors copied into the arena
  NetConfig cfg;
  int d = 0, f = 0, out_dim = 0;
  Dense in_proj;
  struct EncLayer {
    MhaRt attn;
    Dense ff1, ff2;
    LayerNormW ln1, ln2;
  };
  std::vector<EncLayer> enc;
  JointDense lift;
  KpmRt embed_kpm;
  GcnRt embed_gcn;
  Dense embed_lin;
  std::vector<DecoderLayerRt> dec;
  JointDense head;
  Dense root_head, lin_head;

  bool structured() const { return cfg.variant != Variant::kLinear; }

  // DanTransImpl::encode: in_proj, then post-norm encoder layers with the relative mask.
  std::vector<float> encode(const float* features, std::int64_t t) const {
    std::vector<float> x(static_cast<size_t>(t * d));
    in_proj.apply_rows(features, t, x.data());
    std::vector<float> q(x.size()), k(x.size()), v(x.size()), att(x.size()), o(x.size()), scores;
    std::vector<float> hid(static_cast<size_t>(cfg.enc_ff)), ffo(static_cast<size_t>(d));
    for (const EncLayer& l : enc) {
      l.attn.wq.apply_rows(x.data(), t, q.data());
      l.attn.wk.apply_rows(x.data(), t, k.data());
      l.attn.wv.apply_rows(x.data(), t, v.data());
      const int dh = l.attn.dh;
      for (std::int64_t s = 0; s < t; ++s) {
        std::int64_t lo, hi;
        l.attn.rel.range(s, 0, t, &lo, &hi);
        for (int h = 0; h < l.attn.heads; ++h) {
          attend(q.data() + s * d + h * dh, dh, s, lo, hi, l.attn.rel, h,
                 [&](std::int64_t p) { return k.data() + p * d + h * dh; },
                 [&](std::int64_t p) { return v.data() + p * d + h * dh; }, scores, att.data() + s * d + h * dh);
        }
      }
      l.attn.wo.apply_rows(att.data(), t, o.data());
      for (std::int64_t s = 0; s < t; ++s) {
        float* xs = x.data() + s * d;
        for (int c = 0; c < d; ++c) xs[c] += o[s * d + c];
        l.ln1.apply(xs);
        l.ff1.apply(xs, hid.data());
        for (auto& h : hid) h = std::max(h, 0.f);
        l.ff2.apply(hid.data(), ffo.data());
        for (int c = 0; c < d; ++c) xs[c] += ffo[c];
        l.ln2.apply(xs);
      }
    }
    return x;
  }

  // DanTransImpl::decoder_input + embed for one step: -> [J][F] (structured) or [d].
  void embed(const float* prev, const float* kp0, const float* kp1, const float* z, std::vector<float>& din,
             std::vector<float>& h, std::vector<float>& s1, std::vector<float>& s2) const {
    const int c = cfg.decoder_input_per_joint(), nz = cfg.noise_dim, cz = c + nz;
    din.assign(static_cast<size_t>(J) * cz, 0.f);
    for (int j = 0; j < J; ++j) {
      float* o = din.data() + j * cz;
      if (cfg.task != Task::kCurves) {
        std::copy(prev + j * kKeyPosePerJoint, prev + (j + 1) * kKeyPosePerJoint, o);
      } else {
        const float* pj = prev + kRootExtraParams + j * kCurveParamsPerJoint;
        std::copy(pj, pj + kCurveParamsPerJoint, o);
        if (j == 0) std::copy(prev, prev + kRootExtraParams, o + kCurveParamsPerJoint);
        std::copy(kp0 + j * kKeyPosePerJoint, kp0 + (j + 1) * kKeyPosePerJoint, o + kCurveParamsPerJoint + kRootExtraParams);
        std::copy(kp1 + j * kKeyPosePerJoint, kp1 + (j + 1) * kKeyPosePerJoint,
                  o + kCurveParamsPerJoint + kRootExtraParams + kKeyPosePerJoint);
      }
      std::copy(z, z + nz, o + c);
    }
    if (!structured()) {
      h.resize(static_cast<size_t>(d));
      embed_lin.apply(din.data(), h.data());
      for (auto& v : h) v = std::max(v, 0.f);
      return;
    }
    h.resize(static_cast<size_t>(J) * f);
    lift.apply_all(din.data(), h.data());
    if (cfg.variant == Variant::kKpm)
      embed_kpm.apply(h.data(), s1, s2);
    else
      embed_gcn.apply(h.data(), s1);
  }

  void output_head(const float* h, float* y) const {
    if (!structured()) return lin_head.apply(h, y);
    const int per = cfg.task == Task::kCurves ? kCurveParamsPerJoint : kKeyPosePerJoint;
    float* joints = y;
    if (cfg.task == Task::kCurves) {
      root_head.apply(h, y);  // the root joint's features -> the 21 root-translation parameters
      joints = y + kRootExtraParams;
    }
    for (int j = 0; j < J; ++j) head.apply(j, h + j * f, joints + j * per);
  }
};

NetRuntime::NetRuntime(const NetConfig& cfg, const ModelView& file, const std::string& prefix)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  const layout::Net net = layout::net(cfg);
  // The network's tensors in the file: what the runtime copies, but for the few it derives.
  std::size_t expected = 0;
  for (const auto& t : file.tensors)
    if (t.name.starts_with(prefix)) expected += t.values.size();
  m.storage = file.storage();
  m.arena = std::make_unique<FloatArena>(expected + expected / 16);
  Source src{file, prefix, *m.arena, m.storage != nullptr};
  src.derived_from = &m.derived;
  m.cfg = cfg;
  m.d = cfg.d_model;
  m.f = cfg.joint_features;
  m.out_dim = cfg.output_dim();
  m.in_proj.load(src, net.in_proj);
  for (const auto& e : net.enc) {
    Impl::EncLayer l;
    l.attn.load(cfg, src, e.attn);
    l.ff1.load(src, e.ff1);
    l.ff2.load(src, e.ff2);
    l.ln1.load(src, e.ln1);
    l.ln2.load(src, e.ln2);
    m.enc.push_back(std::move(l));
  }
  if (net.embed_lin) m.embed_lin.load(src, *net.embed_lin);
  if (net.lift) m.lift.load(src, *net.lift);
  if (net.embed_kpm) m.embed_kpm.load(src, *net.embed_kpm, m.f);
  if (net.embed_gcn) m.embed_gcn.load(src, *net.embed_gcn, m.f);
  for (const auto& d : net.dec) {
    DecoderLayerRt l;
    l.structured = d.structured();
    if (l.structured) {
      l.s_self.load(cfg, src, *d.s_self);
      l.s_cross.load(cfg, src, *d.s_cross);
      l.has_kpm = d.kpm.has_value();
      if (l.has_kpm)
        l.kpm.load(src, *d.kpm, m.f);
      else
        l.gcn.load(src, *d.gcn, m.f);
      l.ln1.load(src, *d.jln1);
      l.ln2.load(src, *d.jln2);
      l.ln3.load(src, *d.jln3);
    } else {
      l.m_self.load(cfg, src, *d.m_self);
      l.m_cross.load(cfg, src, *d.m_cross);
      l.ff1.load(src, *d.ff1);
      l.ff2.load(src, *d.ff2);
      l.ln1.load(src, *d.ln1);
      l.ln2.load(src, *d.ln2);
      l.ln3.load(src, *d.ln3);
    }
    m.dec.push_back(std::move(l));
  }
  if (net.lin_head) m.lin_head.load(src, *net.lin_head);
  if (net.head) m.head.load(src, *net.head);
  if (net.root_head) m.root_head.load(src, *net.root_head);
}

std::size_t NetRuntime::own_weight_bytes() const { return impl_->arena->used_bytes(); }

void NetRuntime::release_derived() const {
  for (const auto& v : impl_->derived) release_mapped_pages(v);
}

NetRuntime::~NetRuntime() = default;
NetRuntime::NetRuntime(NetRuntime&&) noexcept = default;
NetRuntime& NetRuntime::operator=(NetRuntime&&) noexcept = default;

const NetConfig& NetRuntime::config() const { return impl_->cfg; }

namespace {

// One decoder layer's incremental state: the self-attention keys / values of the last `cap`
// steps (a ring; all steps for global attention) and the cross-attention keys / values of the
// encoder outputs [mlo, mhi) the current chunk's windows cover.
struct LayerCache {
  std::int64_t cap = 0;
  std::vector<float> k, v;
  std::vector<float> ck, cv;
  std::int64_t mlo = 0, mhi = 0;
};

// Scratch vectors of one generation, reused step after step.
struct Scratch {
  std::vector<float> din, h, x, att, tmp, s1, s2, scores, q, hid;
};

}  // namespace

struct NetRuntime::Decoder {
  const Impl& m;
  const std::vector<float>& mem;  // encoder outputs, t x d
  std::int64_t t;
  int width;  // values per step of a decoder state / key / value: J x F (structured) or d
  std::vector<LayerCache> caches;
  Scratch w;

  Decoder(const Impl& impl, const std::vector<float>& memory, std::int64_t steps)
      : m(impl), mem(memory), t(steps), width(impl.structured() ? J * impl.f : impl.d), caches(impl.dec.size()) {
    for (size_t l = 0; l < caches.size(); ++l) {
      const RelBias& r = m.dec[l].self_rel();
      caches[l].cap = r.global ? t : std::min<std::int64_t>(t, -r.rmin + 1);
      caches[l].k.resize(static_cast<size_t>(caches[l].cap * width));
      caches[l].v.resize(caches[l].k.size());
    }
    w.att.resize(static_cast<size_t>(width));
    w.q.resize(static_cast<size_t>(width));
  }

  // The cross-attention keys / values of encoder positions [mlo, mhi) for every layer.
  void set_memory(std::int64_t mlo, std::int64_t mhi) {
    std::vector<size_t> todo;  // the layers whose window moved (global: computed once)
    for (size_t l = 0; l < caches.size(); ++l) {
      LayerCache& c = caches[l];
      if (c.mlo == mlo && c.mhi == mhi && !c.ck.empty()) continue;
      c.mlo = mlo;
      c.mhi = mhi;
      c.ck.resize(static_cast<size_t>((mhi - mlo) * width));
      c.cv.resize(c.ck.size());
      todo.push_back(l);
    }
    if (todo.empty()) return;
    // Rows independent of each other: every layer's on the idle second core when there are enough
    // of them, one thread per chunk (the same values for any number of workers).
    const std::int64_t n = mhi - mlo;
    const int workers = n >= kMinRowsPerWorker * 2 ? hardware_workers(2) : 1;
    in_parallel(static_cast<size_t>(n), workers, [&](size_t begin, size_t end, int) {
      const std::int64_t a = mlo + static_cast<std::int64_t>(begin), b = mlo + static_cast<std::int64_t>(end);
      for (const size_t l : todo) {
        LayerCache& c = caches[l];
        float* ko = c.ck.data() + (a - mlo) * width;
        float* vo = c.cv.data() + (a - mlo) * width;
        if (m.structured()) {
          m.dec[l].s_cross.project_memory(mem.data() + a * m.d, static_cast<int>(b - a), ko, vo);
        } else {
          for (std::int64_t p = a; p < b; ++p, ko += width, vo += width) {
            m.dec[l].m_cross.wk.apply(mem.data() + p * m.d, ko);
            m.dec[l].m_cross.wv.apply(mem.data() + p * m.d, vo);
          }
        }
      }
    });
  }

  // Layer l at step s on the state w.h (in place).
  void layer_step(size_t l, std::int64_t s) {
    const DecoderLayerRt& dl = m.dec[l];
    LayerCache& c = caches[l];
    // Self-attention: this step's K, V into the ring; keys [s - cap + 1, s].
    const std::int64_t slot = s % c.cap;
    float* ks = c.k.data() + slot * width;
    float* vs = c.v.data() + slot * width;
    std::int64_t lo, hi;
    dl.self_rel().range(s, std::max<std::int64_t>(0, s - c.cap + 1), s + 1, &lo, &hi);
    auto self_key = [&](std::int64_t p, int off) { return c.k.data() + (p % c.cap) * width + off; };
    auto self_val = [&](std::int64_t p, int off) { return c.v.data() + (p % c.cap) * width + off; };
    std::int64_t clo, chi;
    dl.cross_rel().range(s, c.mlo, c.mhi, &clo, &chi);
    if (chi <= clo) throw internal_error("runtime: decoder step ", s, " has no encoder output in its window");
    auto cross_key = [&](std::int64_t p, int off) { return c.ck.data() + (p - c.mlo) * width + off; };
    auto cross_val = [&](std::int64_t p, int off) { return c.cv.data() + (p - c.mlo) * width + off; };
    // One attention per head over keys [a, b) (structured: the joints are the heads, dh = F):
    // q -> att, head hh's values at offset hh * dh of each step's `width`.
    auto attend_heads = [&](int heads, int dh, std::int64_t a, std::int64_t b, const RelBias& rel, auto key,
                            auto val) {
      for (int hh = 0; hh < heads; ++hh)
        attend(w.q.data() + hh * dh, dh, s, a, b, rel, hh, [&](std::int64_t p) { return key(p, hh * dh); },
               [&](std::int64_t p) { return val(p, hh * dh); }, w.scores, w.att.data() + hh * dh);
    };
    auto& h = w.h;
    if (m.structured()) {
      const int f = m.f;
      dl.s_self.wk.apply_all(h.data(), ks);
      dl.s_self.wv.apply_all(h.data(), vs);
      dl.s_self.wq.apply_all(h.data(), w.q.data());
      attend_heads(J, f, lo, hi, dl.s_self.rel, self_key, self_val);
      for (int i = 0; i < width; ++i) h[i] += w.att[i];
      dl.ln1.apply_joints(h.data(), f);
      dl.s_cross.wq.apply_all(h.data(), w.q.data());
      attend_heads(J, f, clo, chi, dl.s_cross.rel, cross_key, cross_val);
      for (int i = 0; i < width; ++i) h[i] += w.att[i];
      dl.ln2.apply_joints(h.data(), f);
      w.x = h;
      if (dl.has_kpm)
        dl.kpm.apply(w.x.data(), w.s1, w.s2);
      else
        dl.gcn.apply(w.x.data(), w.s1);
      for (int i = 0; i < width; ++i) h[i] += w.x[i];
      dl.ln3.apply_joints(h.data(), f);
      return;
    }
    const MhaRt& ms = dl.m_self;
    const MhaRt& mc = dl.m_cross;
    const int dh = ms.dh;
    ms.wk.apply(h.data(), ks);
    ms.wv.apply(h.data(), vs);
    ms.wq.apply(h.data(), w.q.data());
    attend_heads(ms.heads, dh, lo, hi, ms.rel, self_key, self_val);
    w.tmp.resize(static_cast<size_t>(width));
    ms.wo.apply(w.att.data(), w.tmp.data());
    for (int i = 0; i < width; ++i) h[i] += w.tmp[i];
    dl.ln1.apply(h.data());
    mc.wq.apply(h.data(), w.q.data());
    attend_heads(mc.heads, dh, clo, chi, mc.rel, cross_key, cross_val);
    mc.wo.apply(w.att.data(), w.tmp.data());
    for (int i = 0; i < width; ++i) h[i] += w.tmp[i];
    dl.ln2.apply(h.data());
    w.hid.resize(static_cast<size_t>(dl.ff1.out));
    dl.ff1.apply(h.data(), w.hid.data());
    for (auto& v : w.hid) v = std::max(v, 0.f);
    dl.ff2.apply(w.hid.data(), w.tmp.data());
    for (int i = 0; i < width; ++i) h[i] += w.tmp[i];
    dl.ln3.apply(h.data());
  }
};

std::vector<float> NetRuntime::generate(const float* features, std::int64_t t, const float* z,
                                        const float* key_poses) const {
  // DanTransImpl::generate_impl: chunks of 64 steps; per chunk the cross-attention K, V of the
  // encoder outputs the chunk's windows cover; per step the decoder layers with a self cache.
  const Impl& m = *impl_;
  const int od = m.out_dim;
  if (t <= 0) return {};
  std::vector<float> out(static_cast<size_t>(t * od));
  if (m.cfg.task == Task::kCurves && !key_poses) throw internal_error("runtime: stage 2 needs key poses");
  if (m.cfg.noise_dim > 0 && !z) throw internal_error("runtime: the network needs noise z");
  const std::vector<float> mem = m.encode(features, t);
  Decoder dec(m, mem, t);
  const RelBias& cross0 = m.dec.front().cross_rel();
  const std::int64_t reach = cross0.global ? -1 : cross0.rmax;
  std::vector<float> prev(static_cast<size_t>(od), 0.f);
  const std::int64_t chunk = 64;
  for (std::int64_t a = 0; a < t; a += chunk) {
    const std::int64_t e = std::min(t, a + chunk);
    dec.set_memory(reach < 0 ? 0 : std::max<std::int64_t>(0, a - reach),
                   reach < 0 ? t : std::min<std::int64_t>(t, e + reach));
    for (std::int64_t s = a; s < e; ++s) {
      const float* kp0 = key_poses ? key_poses + s * kKeyPoseDim : nullptr;
      const float* kp1 = key_poses ? key_poses + (s + 1) * kKeyPoseDim : nullptr;
      m.embed(prev.data(), kp0, kp1, z, dec.w.din, dec.w.h, dec.w.s1, dec.w.s2);
      for (size_t l = 0; l < m.dec.size(); ++l) dec.layer_step(l, s);
      float* y = out.data() + s * od;
      m.output_head(dec.w.h.data(), y);
      if (m.cfg.feedback) std::copy(y, y + od, prev.begin());  // else the input stays zero (config.h)
    }
  }
  return out;
}

}  // namespace df::model

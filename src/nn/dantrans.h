// DanTrans in LibTorch (docs/DESIGN.md §5; paper "Network Structure of DanTrans"): the wave encoder,
// the motion decoder with the output-embedding KPM, N_dec layers of structured masked
// self-attention + SMAM cross-attention + KPM, per-joint output heads, the noise input, the
// relative attention masks, the ablation variants, the discriminator, and incremental
// (KV-cached, chunk-encoded) generation.
//
// Tensor layouts (B batch, T steps, J = 24 joints, F joint features, d = d_model):
//   features     [B, T, input_dim]   normalised inputs (per beat / per segment / per frame)
//   targets      [B, T, output_dim]  168 (key poses, joint-major j*7+k) or 693 (curve params,
//                                    curve-major 7*curve+p, see config.h)
//   key_poses    [B, T+1, 168]       stage 2 only: the key poses bounding each segment
//   z            [B, noise_dim]      noise, once per dance
//
// Every module is built from its node of model/layout.h (names, shapes, initialisation), the
// table the runtime and the model file use too.
//
//   DanTrans net(cfg);                       // random init (torch::manual_seed first)
//   auto dec_in = net->decoder_input(shift_right(targets), key_poses);
//   auto out = net->forward(features, dec_in, z);     // teacher-forced, [B, T, output_dim]
//   net->eval();
//   auto gen = net->generate(features, z, key_poses); // incremental, O(T x window)
//
// BatchNorm (inside every FK-IK block's FC): training mode normalises with the statistics of
// the batch (over all B x T steps; this mixes time steps, so causality and incremental
// equality hold in eval mode only); eval mode uses the running statistics, so a step's output
// depends only on its own inputs and incremental inference equals the full forward.
#pragma once

#include <ATen/ATen.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <array>
#include <memory>
#include <vector>

#include "model/config.h"
#include "model/layout.h"

// The LibTorch side of the networks that df::model describes (config, tensor table, runtime).
namespace df::nn {

using at::Tensor;
using model::Attention;
using model::NetConfig;

// Per-joint linear layer, J independent weights as ONE [J, in, out] tensor.
class JointLinearImpl : public torch::nn::Module {
 public:
  explicit JointLinearImpl(const model::layout::JointLinear& l);
  // x [..., J, in] -> [..., J, out]
  Tensor forward(const Tensor& x);
  // x [N, L, in] for the joints `idx` (L int64 indices) -> [N, L, out]
  Tensor forward_subset(const Tensor& x, const Tensor& idx);
  Tensor weight, bias;  // [J, in, out], [J, out]
};
TORCH_MODULE(JointLinear);

// Per-joint BatchNorm over the features: statistics per (joint, feature) channel.
class JointBatchNormImpl : public torch::nn::Module {
 public:
  explicit JointBatchNormImpl(const model::layout::JointBatchNorm& l);
  Tensor forward_subset(const Tensor& x, const Tensor& idx);  // x [N, L, F]
  Tensor gamma, beta, running_mean, running_var;              // [J, F]
  Tensor num_batches_tracked;
  double momentum = 0.1, eps = 1e-5;
};
TORCH_MODULE(JointBatchNorm);

// FC = BatchNorm-Linear-ReLU, one per joint (no sharing).
class JointFcImpl : public torch::nn::Module {
 public:
  explicit JointFcImpl(const model::layout::JointFc& l);
  Tensor forward_subset(const Tensor& x, const Tensor& idx);
  // Level l of TreeLevels::smpl(); uses the folded weights when fold() was called.
  Tensor forward_level(const Tensor& x, size_t level);
  // Inference speed-up: folds the BatchNorm running statistics into per-level Linear weights
  // (W' = diag(gamma / sqrt(var + eps)) W, b' = b + (beta - mean * scale) W), so a level is
  // one batched matmul + ReLU. Only valid in eval mode; unfold() drops the copies.
  void fold();
  void unfold();
  JointBatchNorm bn{nullptr};
  JointLinear lin{nullptr};
  std::vector<Tensor> folded_w, folded_b;
};
TORCH_MODULE(JointFc);

// The skeleton's tree as index tensors, level by level (motion::smpl_skeleton().levels()).
struct TreeLevels {
  std::vector<Tensor> joints;      // per level: int64 joint ids
  std::vector<Tensor> parent_pos;  // per level >= 1: position of each joint's parent in level-1
  Tensor inverse;                  // SMPL joint id -> position in concat(levels)
  static const TreeLevels& smpl();
};

// FK-IK block (paper Fig. 3): FK from the root level by level (child = FC(x_child + FK_parent)),
// then IK from the leaves (node = FC(FK_node + sum of children's IK)).
class FkIkBlockImpl : public torch::nn::Module {
 public:
  explicit FkIkBlockImpl(const model::layout::FkIkBlock& l);
  Tensor forward(const Tensor& x);  // [N, J, F] -> [N, J, F] (IK outputs)
  // Both passes' outputs, for tests: {FK outputs, IK outputs}, each [N, J, F].
  std::pair<Tensor, Tensor> forward_both(const Tensor& x);
  JointFc fk{nullptr}, ik{nullptr};
};
TORCH_MODULE(FkIkBlock);

// KPM: a stack of FK-IK blocks; x [..., J, F].
class KpmImpl : public torch::nn::Module {
 public:
  explicit KpmImpl(const model::layout::Kpm& l);
  Tensor forward(const Tensor& x);
  std::vector<FkIkBlock> blocks;
};
TORCH_MODULE(Kpm);

// The "KPM -> GNN" replacement: layers of H' = ReLU(A_hat H W + b), A_hat the symmetric-
// normalised skeleton adjacency with self loops (ref: Kipf & Welling 2017, eq. 2).
class SkeletonGcnImpl : public torch::nn::Module {
 public:
  explicit SkeletonGcnImpl(const model::layout::SkeletonGcn& l);
  Tensor forward(const Tensor& x);  // [..., J, F]
  Tensor adjacency;                 // [J, J] buffer
  std::vector<torch::nn::Linear> layers;
};
TORCH_MODULE(SkeletonGcn);

// Relative attention bias (the masks of Table 3): adds a [H or 1, Tq, Tk] bias computed from
// the query / key positions, -inf outside the window (or in the future when causal).
class RelativeBiasImpl : public torch::nn::Module {
 public:
  RelativeBiasImpl(const NetConfig& cfg, const model::layout::RelativeBias& l);
  // Positions q_pos0 .. q_pos0+Tq-1 and k_pos0 .. k_pos0+Tk-1 (absolute steps; only their
  // difference matters).
  Tensor bias(int64_t q_pos0, int64_t tq, int64_t k_pos0, int64_t tk, const at::TensorOptions& o);
  // Eval-mode memo of bias() by (tq, tk, q_pos0 - k_pos0): incremental steps reuse it.
  // DanTrans::generate enables it for its duration (the learned bias must not change meanwhile).
  void set_memo(bool on) { memo_on_ = on; memo_.clear(); }
  // Oldest key offset a query sees (window-1 causal, half window otherwise; -1 = unbounded).
  int64_t reach_back() const { return reach_back_; }
  Attention kind;
  bool causal;
  int64_t rmin = 0, rmax = 0;  // valid relative offsets r = k - q
  double sigma = 4;
  Tensor learned;  // [H, rmax - rmin + 1] for kLearned, else undefined
 private:
  int64_t reach_back_ = -1;
  bool memo_on_ = false;
  std::vector<std::pair<std::array<int64_t, 3>, Tensor>> memo_;
};
TORCH_MODULE(RelativeBias);

// softmax(q k^T / sqrt(dh) + bias) v; q [B, H, Tq, dh], k, v [B, H, Tk, dh], bias [H|1, Tq, Tk].
Tensor attend(const Tensor& q, const Tensor& k, const Tensor& v, const Tensor& bias,
              double dropout, bool training);

// Standard multi-head attention (encoder, and the kLinear decoder) on [B, T, d].
class MultiHeadAttentionImpl : public torch::nn::Module {
 public:
  MultiHeadAttentionImpl(const NetConfig& cfg, const model::layout::MultiHeadAttention& l);
  // Projections kept apart so that incremental decoding can cache K, V.
  Tensor project_q(const Tensor& x);                           // [B, T, d] -> [B, H, T, dh]
  std::pair<Tensor, Tensor> project_kv(const Tensor& x);       // -> [B, H, T, dh] x 2
  Tensor attend_out(const Tensor& q, const Tensor& k, const Tensor& v, int64_t q_pos0,
                    int64_t k_pos0);                           // -> [B, Tq, d]
  Tensor forward(const Tensor& xq, const Tensor& xkv, int64_t q_pos0 = 0, int64_t k_pos0 = 0);
  int heads, dh;
  double dropout;
  torch::nn::Linear wq{nullptr}, wk{nullptr}, wv{nullptr}, wo{nullptr};
  RelativeBias rel{nullptr};
};
TORCH_MODULE(MultiHeadAttention);

// Structured attention: the 24 joints are the heads. Queries from the decoder state through
// per-joint F -> F linears; keys and values from `kv_dim`-wide inputs through per-joint
// kv_dim -> F linears computed as ONE matmul over a [J, kv_dim, F] weight. No concatenation,
// no output projection: head j's result is joint j's feature (paper "Structured Multi-Head
// Attention"). kv_dim = F (self-attention over the joint's own state) or d (SMAM).
class StructuredAttentionImpl : public torch::nn::Module {
 public:
  StructuredAttentionImpl(const NetConfig& cfg, const model::layout::StructuredAttention& l);
  Tensor project_q(const Tensor& x);                      // [B, T, J, F] -> [B, J, T, F]
  std::pair<Tensor, Tensor> project_kv(const Tensor& m);  // [B, T, J, F] or [B, T, d] -> [B, J, T, F] x 2
  Tensor attend_out(const Tensor& q, const Tensor& k, const Tensor& v, int64_t q_pos0,
                    int64_t k_pos0);                      // -> [B, Tq, J, F]
  int features, kv_dim;
  bool self_attention;
  double dropout;
  JointLinear wq{nullptr};
  Tensor wk, wv, bk, bv;  // [J, kv_dim, F], [J, F]
  RelativeBias rel{nullptr};
};
TORCH_MODULE(StructuredAttention);

// Layer norm over the F features of each joint, separate affine parameters per joint.
class JointLayerNormImpl : public torch::nn::Module {
 public:
  explicit JointLayerNormImpl(const model::layout::JointLayerNorm& l);
  Tensor forward(const Tensor& x);  // [..., J, F]
  Tensor gamma, beta;
  int features;
};
TORCH_MODULE(JointLayerNorm);

// Standard post-norm transformer encoder layer with a relative-bias mask (Vaswani 2017).
class EncoderLayerImpl : public torch::nn::Module {
 public:
  EncoderLayerImpl(const NetConfig& cfg, const model::layout::EncoderLayer& l);
  Tensor forward(const Tensor& x);  // [B, T, d]
  MultiHeadAttention attn{nullptr};
  torch::nn::Linear ff1{nullptr}, ff2{nullptr};
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  double dropout;
};
TORCH_MODULE(EncoderLayer);

// Per-layer incremental state: the self-attention keys / values of the last steps (at most the
// window), and the cross-attention keys / values of the current encoder chunk.
struct LayerCache {
  Tensor k, v;            // self-attention cache, time dim = 2
  Tensor ck, cv;          // cross-attention K, V over encoder positions [mem_pos0, ...)
  int64_t mem_pos0 = 0;
};

// One decoder layer; structured (kKpm, kGnn) or standard (kLinear) by config.
class DecoderLayerImpl : public torch::nn::Module {
 public:
  DecoderLayerImpl(const NetConfig& cfg, const model::layout::DecoderLayer& l);
  // Teacher-forced: x [B, T, J, F] (or [B, T, d]), mem [B, Tm, d] aligned with x's steps.
  Tensor forward(const Tensor& x, const Tensor& mem);
  // Sets the cross-attention K, V for encoder outputs `mem` that start at step mem_pos0.
  void set_memory(LayerCache& c, const Tensor& mem, int64_t mem_pos0);
  // One step at position t: x [B, 1, ...]; appends to the self-attention cache.
  Tensor step(const Tensor& x, int64_t t, LayerCache& c);
  Tensor feed_forward(const Tensor& x);
  bool structured;
  double dropout;
  int64_t self_reach = -1, cross_reach = -1;
  StructuredAttention s_self{nullptr}, s_cross{nullptr};
  MultiHeadAttention m_self{nullptr}, m_cross{nullptr};
  Kpm kpm{nullptr};
  SkeletonGcn gcn{nullptr};
  torch::nn::Linear ff1{nullptr}, ff2{nullptr};
  JointLayerNorm jln1{nullptr}, jln2{nullptr}, jln3{nullptr};
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr}, ln3{nullptr};
};
TORCH_MODULE(DecoderLayer);

// The previous-step outputs shifted one step right (zeros at step 0): [B, T, D] -> [B, T, D].
Tensor shift_right(const Tensor& targets);

class DanTransImpl : public torch::nn::Module {
 public:
  explicit DanTransImpl(const NetConfig& cfg);
  const NetConfig& config() const { return cfg_; }

  // Decoder input [B, T, J, decoder_input_per_joint()] from the right-shifted previous outputs
  // [B, T, output_dim] and (stage 2) the key poses [B, T+1, 168].
  Tensor decoder_input(const Tensor& prev_outputs, const Tensor& key_poses = {}) const;
  // Encoder: [B, T, input_dim] -> [B, T, d].
  Tensor encode(const Tensor& features);
  // Encoder outputs for steps [lo, hi) computed from the inputs within the encoder's receptive
  // field only (equal to encode(features)[lo:hi] for local masks; the whole sequence for global).
  Tensor encode_range(const Tensor& features, int64_t lo, int64_t hi);
  // Teacher-forced forward: -> [B, T, output_dim].
  Tensor forward(const Tensor& features, const Tensor& dec_in, const Tensor& z);
  // Autoregressive generation with incremental state (eval mode expected): encoder in chunks,
  // decoder self-attention KV cache limited to the window. -> [B, T, output_dim].
  Tensor generate(const Tensor& features, const Tensor& z, const Tensor& key_poses = {},
                  int64_t chunk = 64);

  int64_t parameter_count() const;
  // Switches the inference speed-ups (folded BatchNorm, memoised attention biases) on or off;
  // generate() turns them on for its duration and off at the end.
  void set_inference_mode(bool on);

  torch::nn::Linear in_proj{nullptr};
  std::vector<EncoderLayer> enc;
  // Output embedding: per-joint lift (inputs + z -> F), then KPM with one FK-IK block
  // (kGnn: 2 GCN layers; kLinear: one Linear(J*(C+z) -> d) + ReLU).
  JointLinear lift{nullptr};
  Kpm embed_kpm{nullptr};
  SkeletonGcn embed_gcn{nullptr};
  torch::nn::Linear embed_lin{nullptr};
  std::vector<DecoderLayer> dec;
  JointLinear head{nullptr};             // per-joint F -> 7 or 28
  torch::nn::Linear root_head{nullptr};  // stage 2: root F -> 21
  torch::nn::Linear lin_head{nullptr};   // kLinear: d -> output_dim

 private:
  Tensor embed(const Tensor& dec_in, const Tensor& z);
  Tensor generate_impl(const Tensor& features, const Tensor& z, const Tensor& key_poses, int64_t chunk);
  Tensor output_head(const Tensor& x);
  NetConfig cfg_;
};
TORCH_MODULE(DanTrans);

// Discriminator: 3-layer MLP on the music features + 3-layer MLP on the outputs and their change
// from the previous step, per step, concatenated, linear classifier, averaged over the sequence
// -> logits [B] (paper "Training Objective"; the step change is ours: docs/TRAINING.md "Recipe").
class DiscriminatorImpl : public torch::nn::Module {
 public:
  explicit DiscriminatorImpl(const NetConfig& cfg);
  Tensor forward(const Tensor& features, const Tensor& outputs);
  torch::nn::Linear m1{nullptr}, m2{nullptr}, m3{nullptr};
  torch::nn::Linear p1{nullptr}, p2{nullptr}, p3{nullptr};
  torch::nn::Linear cls{nullptr};
};
TORCH_MODULE(Discriminator);

// Noise z for a dance: dim values from N(0, 1), portable across platforms and Torch versions
// (splitmix64 + Box-Muller on the seed). -> [1, dim].
Tensor noise_for_seed(std::uint64_t seed, int dim);

int64_t parameter_count(const torch::nn::Module& m);

}  // namespace df::nn

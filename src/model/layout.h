// The DanTrans networks' tensors, in one table: for a NetConfig, every module of the network
// with its path, its own tensors (name, shape, initialisation) and its sub-modules, in the order
// the LibTorch modules register them. Three things are built from it and from nothing else: the
// LibTorch modules (nn/dantrans.cpp), the Torch-free runtime (model/runtime.cpp) and the model
// file's tensor list (model_tensor_specs, model_file.h). Torch-free.
//
//   const df::model::layout::Net net = df::model::layout::net(cfg);
//   net.enc[0].attn.wq.weight.name   // "enc0.attn.wq.weight", shape [d, d]
//   df::model::layout::tensors(net, "stage1.")  // every tensor, named "stage1.<path>"
//
// Names are paths from the network's root, "." between modules; a LibTorch module registers a
// tensor or a sub-module under the path's last component (leaf). Shapes use J = 24 joints,
// F = joint_features, d = d_model.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "model/config.h"

namespace df::model {

// One tensor a network needs: its name ("dec0.self.wk"), shape, and how a fresh network
// initialises it (ref: torch.nn.Linear's default, uniform in +-1/sqrt(fan_in); norms 1 / 0).
struct TensorSpec {
  enum class Init { kUniform, kOnes, kZeros, kAdjacency };
  std::string name;
  std::vector<std::int64_t> shape;
  Init init = Init::kUniform;
  double bound = 0;     // kUniform: +-bound
  bool buffer = false;  // running statistics / constants (not counted as parameters)
  std::int64_t numel() const;
};

namespace layout {

// The last component of a path: "enc0.attn.wq" -> "wq".
std::string leaf(const std::string& path);

// torch::nn::Linear(in, out): weight [out, in], bias [out] (the names LibTorch gives them).
struct Linear {
  std::string path;
  int in = 0, out = 0;
  TensorSpec weight, bias;
};
// Per-joint linear: weight [J, in, out], bias [J, out].
struct JointLinear {
  std::string path;
  int in = 0, out = 0;
  TensorSpec weight, bias;
};
// torch::nn::LayerNorm(dim): weight, bias [dim].
struct LayerNorm {
  std::string path;
  int dim = 0;
  TensorSpec weight, bias;
};
// Layer norm per joint over its F features: gamma, beta [J, F].
struct JointLayerNorm {
  std::string path;
  int features = 0;
  TensorSpec gamma, beta;
};
// BatchNorm per (joint, feature) channel: gamma, beta, running_mean, running_var [J, F].
struct JointBatchNorm {
  std::string path;
  int features = 0;
  TensorSpec gamma, beta, running_mean, running_var;
};
// FC = BatchNorm-Linear-ReLU per joint.
struct JointFc {
  std::string path;
  JointBatchNorm bn;
  JointLinear lin;
};
struct FkIkBlock {
  std::string path;
  JointFc fk, ik;
};
struct Kpm {
  std::string path;
  std::vector<FkIkBlock> blocks;
};
// The "KPM -> GNN" layers: the skeleton adjacency [J, J] (a buffer), then the layers F -> F.
struct SkeletonGcn {
  std::string path;
  TensorSpec adjacency;
  std::vector<Linear> layers;
};
// The masks of Table 3; a learned table [heads, span] only for Attention::kLearned.
struct RelativeBias {
  std::string path;
  int heads = 1;
  bool causal = false;
  std::optional<TensorSpec> learned;
};
struct MultiHeadAttention {
  std::string path;
  int d = 0, heads = 1;
  Linear wq, wk, wv, wo;
  RelativeBias rel;
};
// Joints = heads: per-joint query F -> F, keys / values kv_dim -> F as [J, kv_dim, F] with
// [J, F] biases (kv_dim = F for self-attention, d for SMAM).
struct StructuredAttention {
  std::string path;
  int kv_dim = 0, features = 0;
  bool self = false;
  JointLinear wq;
  TensorSpec wk, wv, bk, bv;
  RelativeBias rel;
};
struct EncoderLayer {
  std::string path;
  MultiHeadAttention attn;
  Linear ff1, ff2;
  LayerNorm ln1, ln2;
};
// Structured (kKpm, kGnn): s_self, s_cross, kpm or gcn, jln1..3. kLinear: m_self, m_cross,
// ff1, ff2, ln1..3. (LibTorch registers either set under the same names.)
struct DecoderLayer {
  std::string path;
  std::optional<StructuredAttention> s_self, s_cross;
  std::optional<Kpm> kpm;
  std::optional<SkeletonGcn> gcn;
  std::optional<JointLayerNorm> jln1, jln2, jln3;
  std::optional<MultiHeadAttention> m_self, m_cross;
  std::optional<Linear> ff1, ff2;
  std::optional<LayerNorm> ln1, ln2, ln3;
  bool structured() const { return s_self.has_value(); }
};
// A whole DanTrans network. Embedding: lift + embed_kpm (kKpm), lift + embed_gcn (kGnn) or
// embed_lin (kLinear). Head: head (+ root_head for kCurves), or lin_head (kLinear).
struct Net {
  NetConfig config;
  Linear in_proj;
  std::vector<EncoderLayer> enc;
  std::optional<JointLinear> lift;
  std::optional<Kpm> embed_kpm;
  std::optional<SkeletonGcn> embed_gcn;
  std::optional<Linear> embed_lin;
  std::vector<DecoderLayer> dec;
  std::optional<JointLinear> head;
  std::optional<Linear> root_head, lin_head;
};
// The discriminator: music MLP m1..m3, output MLP p1..p3 (on the output and its step change),
// classifier cls.
struct Discriminator {
  Linear m1, m2, m3, p1, p2, p3, cls;
};

// cfg must be valid (NetConfig::validate).
Net net(const NetConfig& cfg);
Discriminator discriminator(const NetConfig& cfg);

// Every tensor, names prefixed with `prefix`, module by module in registration order.
std::vector<TensorSpec> tensors(const Net& net, const std::string& prefix);
std::vector<TensorSpec> tensors(const Discriminator& disc, const std::string& prefix);

}  // namespace layout
}  // namespace df::model

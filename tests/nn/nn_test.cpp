// Tests of the DanTrans networks in LibTorch and their model file (tiny configs: seconds).
#include <gtest/gtest.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <set>

#include "base/error.h"
#include "base/file.h"
#include "nn/bench.h"
#include "model/config.h"
#include "nn/dantrans.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "model/runtime.h"
#include "nn/torch_model.h"
#include "motion/skeleton.h"
#include "golden_inputs.h"
#include "model_fixtures.h"
#include "test_util.h"

namespace df::nn {
namespace {

using namespace df::model;

NetConfig tiny(Task task, Variant v = Variant::kKpm, Attention a = Attention::kLearned) {
  return test::tiny_net(task, v, a);
}

// Random learned biases and BatchNorm running statistics, so that tests see non-trivial values.
void randomize_state(torch::nn::Module& m, std::uint64_t seed) {
  at::manual_seed(seed);
  at::NoGradGuard g;
  for (auto& p : m.named_parameters(true)) {
    if (p.key().find("learned") != std::string::npos) p.value().normal_(0, 0.5);
  }
  for (auto& b : m.named_buffers(true)) {
    if (b.key().find("running_mean") != std::string::npos) b.value().normal_(0, 0.3);
    if (b.key().find("running_var") != std::string::npos) b.value().uniform_(0.5, 1.5);
  }
}

struct Inputs {
  Tensor x, kp, z, targets;
};

Inputs random_inputs(const NetConfig& c, int64_t b, int64_t t, std::uint64_t seed) {
  at::manual_seed(seed);
  Inputs in;
  in.x = at::randn({b, t, c.input_dim});
  in.kp = c.task == Task::kCurves ? at::randn({b, t + 1, kKeyPoseDim}) * 0.5 : Tensor();
  in.z = at::randn({b, c.noise_dim});
  in.targets = at::randn({b, t, c.output_dim()}) * 0.5;
  return in;
}

double max_abs_diff(const Tensor& a, const Tensor& b) { return (a - b).abs().max().item<double>(); }

std::vector<NetConfig> all_variants() {
  std::vector<NetConfig> v;
  for (Task t : {Task::kKeyPoses, Task::kCurves})
    for (Variant var : {Variant::kKpm, Variant::kLinear, Variant::kGnn}) v.push_back(tiny(t, var));
  v.push_back(tiny(Task::kCurveToFrames, Variant::kLinear));
  v.back().input_dim = audio::kFrameFeatureDim;
  // Without decoder feedback (NetConfig::feedback, the shipped stage 1).
  v.push_back(tiny(Task::kKeyPoses, Variant::kKpm));
  v.back().feedback = false;
  v.push_back(tiny(Task::kCurves, Variant::kLinear));
  v.back().feedback = false;
  return v;
}

std::string name_of(const NetConfig& c) {
  return to_string(c.task) + "/" + to_string(c.variant) + "/" + to_string(c.attention) +
         (c.feedback ? "" : "/no-feedback");
}

TEST(dantrans_test, without_feedback_generation_equals_the_forward_pass_on_zeros) {
  // feedback = false: the decoder never sees its own outputs, so incremental generation is the
  // teacher-forced forward with a zero history, whatever the outputs were.
  for (Task task : {Task::kKeyPoses, Task::kCurves}) {
    NetConfig c = tiny(task, Variant::kKpm);
    c.feedback = false;
    DanTrans net(c);
    randomize_state(*net, 5);
    net->eval();
    Inputs in = random_inputs(c, 2, 23, 3);
    const Tensor gen = net->generate(in.x, in.z, in.kp);
    const Tensor fwd = net->forward(in.x, net->decoder_input(at::zeros_like(in.targets), in.kp), in.z);
    EXPECT_LT(max_abs_diff(gen, fwd), 1e-4) << to_string(task);
    // With feedback the same weights give another dance (the flag is not ignored).
    NetConfig cf = c;
    cf.feedback = true;
    DanTrans fb(cf);
    randomize_state(*fb, 5);  // the same weights
    fb->eval();
    EXPECT_GT(max_abs_diff(fb->generate(in.x, in.z, in.kp), gen), 1e-3) << to_string(task);
  }
}

TEST(dantrans_test, output_shapes_for_any_number_of_steps) {
  for (const NetConfig& c : all_variants()) {
    at::manual_seed(1);
    DanTrans net(c);
    net->eval();
    for (int64_t t : {1, 2, 7, 19}) {
      Inputs in = random_inputs(c, 2, t, 3);
      Tensor out = net->forward(in.x, net->decoder_input(shift_right(in.targets), in.kp), in.z);
      EXPECT_EQ(out.sizes().vec(), (std::vector<int64_t>{2, t, c.output_dim()})) << name_of(c);
      Tensor gen = net->generate(in.x, in.z, in.kp, 4);
      EXPECT_EQ(gen.sizes().vec(), (std::vector<int64_t>{2, t, c.output_dim()})) << name_of(c);
      EXPECT_TRUE(at::isfinite(gen).all().item<bool>()) << name_of(c);
    }
  }
  EXPECT_EQ(tiny(Task::kKeyPoses).output_dim(), 168);
  EXPECT_EQ(tiny(Task::kCurves).output_dim(), 693);
}

TEST(dantrans_test, decoder_is_causal_and_music_lookahead_is_bounded) {
  for (Attention a : {Attention::kGlobal, Attention::kLocal, Attention::kGaussian, Attention::kLearned}) {
    for (Variant v : {Variant::kKpm, Variant::kLinear}) {
      const NetConfig c = tiny(Task::kCurves, v, a);
      at::manual_seed(2);
      DanTrans net(c);
      randomize_state(*net, 5);
      net->eval();
      const int64_t t_len = 20, t = 9;
      Inputs in = random_inputs(c, 1, t_len, 4);
      Tensor prev = shift_right(in.targets);
      Tensor base = net->forward(in.x, net->decoder_input(prev, in.kp), in.z);
      // Decoder inputs (previous outputs and key poses) after step t.
      Tensor prev2 = prev.clone();
      prev2.narrow(1, t + 1, t_len - t - 1).normal_();
      Tensor kp2 = in.kp.clone();
      kp2.narrow(1, t + 2, t_len - t - 1).normal_();
      Tensor out = net->forward(in.x, net->decoder_input(prev2, kp2), in.z);
      EXPECT_EQ(max_abs_diff(out.narrow(1, 0, t + 1), base.narrow(1, 0, t + 1)), 0.0) << to_string(a);
      EXPECT_GT(max_abs_diff(out.narrow(1, t + 1, t_len - t - 1), base.narrow(1, t + 1, t_len - t - 1)), 1e-4)
          << to_string(a) << ": later steps must see their inputs";
      // Music after t + lookahead: the encoder and the cross-attention are local (centred).
      if (a != Attention::kGlobal) {
        const int64_t look = (c.n_enc + 1) * c.half_window();
        Tensor x2 = in.x.clone();
        x2.narrow(1, t + look + 1, t_len - t - look - 1).normal_();
        Tensor out2 = net->forward(x2, net->decoder_input(prev, in.kp), in.z);
        EXPECT_EQ(max_abs_diff(out2.narrow(1, 0, t + 1), base.narrow(1, 0, t + 1)), 0.0) << to_string(a);
      }
    }
  }
}

TEST(dantrans_test, incremental_generation_equals_teacher_forced_forward) {
  std::vector<NetConfig> configs = all_variants();
  for (Attention a : {Attention::kGlobal, Attention::kLocal, Attention::kGaussian})
    configs.push_back(tiny(Task::kKeyPoses, Variant::kKpm, a));
  NetConfig deeper = tiny(Task::kCurves);
  deeper.n_enc = 2;
  deeper.n_dec = 2;
  configs.push_back(deeper);
  for (const NetConfig& c : configs) {
    at::manual_seed(3);
    DanTrans net(c);
    randomize_state(*net, 6);
    net->eval();
    Inputs in = random_inputs(c, 2, 29, 7);
    for (int64_t chunk : {1, 5, 64}) {
      Tensor gen = net->generate(in.x, in.z, in.kp, chunk);
      const Tensor history = c.feedback ? shift_right(gen) : at::zeros_like(gen);
      Tensor tf = net->forward(in.x, net->decoder_input(history, in.kp), in.z);
      EXPECT_LT(max_abs_diff(gen, tf), 1e-5) << name_of(c) << " chunk " << chunk;
    }
  }
}

TEST(dantrans_test, incremental_equals_forward_at_the_default_size) {
  for (Task task : {Task::kKeyPoses, Task::kCurves}) {
    NetConfig c = default_net_config(task, "default");
    at::manual_seed(21);
    DanTrans net(c);
    randomize_state(*net, 22);
    net->eval();
    Inputs in = random_inputs(c, 1, 40, 23);
    Tensor gen = net->generate(in.x, in.z, in.kp, 16);
    Tensor tf = net->forward(in.x, net->decoder_input(shift_right(gen), in.kp), in.z);
    EXPECT_LT(max_abs_diff(gen, tf), 1e-5) << to_string(task);
  }
}

TEST(dantrans_test, encode_range_equals_full_encoding) {
  NetConfig c = tiny(Task::kKeyPoses);
  c.n_enc = 3;
  at::manual_seed(4);
  DanTrans net(c);
  randomize_state(*net, 8);
  net->eval();
  Tensor x = at::randn({1, 40, c.input_dim});
  Tensor full = net->encode(x);
  for (auto [lo, hi] : std::vector<std::pair<int64_t, int64_t>>{{0, 5}, {10, 17}, {33, 40}})
    EXPECT_LT(max_abs_diff(net->encode_range(x, lo, hi), full.narrow(1, lo, hi - lo)), 1e-5);
}

// Joints reached from `j`: its subtree (FK), plus its ancestors (IK).
std::set<int> subtree(int j) {
  const auto& sk = motion::smpl_skeleton();
  std::set<int> s{j};
  for (int k = 0; k < kNumJoints; ++k)  // parents come before children
    if (sk.parents[k] != motion::kNoParent && s.count(sk.parents[k])) s.insert(k);
  return s;
}

TEST(fkik_test, a_change_reaches_exactly_the_joints_the_tree_says) {
  const auto& sk = motion::smpl_skeleton();
  at::manual_seed(5);
  NetConfig c = tiny(Task::kKeyPoses);
  c.joint_features = 6;
  FkIkBlock block(layout::net(c).embed_kpm->blocks.at(0));
  randomize_state(*block, 9);
  block->eval();
  Tensor x = at::randn({3, kNumJoints, 6});
  auto [fk0, ik0] = block->forward_both(x);
  for (int j = 0; j < kNumJoints; ++j) {
    Tensor x2 = x.clone();
    x2.select(1, j).add_(at::randn({3, 6}) * 3 + 2);
    auto [fk1, ik1] = block->forward_both(x2);
    const std::set<int> fk_expect = subtree(j);
    std::set<int> ik_expect = fk_expect;
    for (int p = sk.parents[j]; p != motion::kNoParent; p = sk.parents[p]) ik_expect.insert(p);
    for (int k = 0; k < kNumJoints; ++k) {
      const double dfk = max_abs_diff(fk1.select(1, k), fk0.select(1, k));
      const double dik = max_abs_diff(ik1.select(1, k), ik0.select(1, k));
      EXPECT_EQ(dfk > 0, fk_expect.count(k) > 0) << "FK: change at " << sk.names[j] << ", joint " << sk.names[k];
      EXPECT_EQ(dik > 0, ik_expect.count(k) > 0) << "IK: change at " << sk.names[j] << ", joint " << sk.names[k];
    }
  }
}

TEST(fkik_test, levels_cover_the_skeleton_in_topological_order) {
  const TreeLevels& t = TreeLevels::smpl();
  int64_t n = 0;
  for (const auto& l : t.joints) n += l.numel();
  EXPECT_EQ(n, kNumJoints);
  EXPECT_EQ(t.joints.front().numel(), 1);
  EXPECT_EQ(t.joints.front()[0].item<int64_t>(), 0);
}

ModelConfig tiny_model() { return test::tiny_model_config(); }

std::vector<audio::StepFeatures> random_features(int n, std::uint64_t seed) {
  at::manual_seed(seed);
  Tensor r = at::randn({n, audio::kStepFeatureDim});
  std::vector<audio::StepFeatures> v(n);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < audio::kStepFeatureDim; ++d) v[i][d] = r[i][d].item<float>();
  return v;
}

TEST(model_test, same_seed_same_networks_and_same_dance) {
  Model a = Model::create(tiny_model(), true, 11), b = Model::create(tiny_model(), true, 11);
  auto ta = a.named_tensors(), tb = b.named_tensors();
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) EXPECT_TRUE(ta[i].second.equal(tb[i].second)) << ta[i].first;
  Generator g(to_model_file(a));
  const auto feats = random_features(12, 1);
  const auto k1 = g.generate_key_poses(feats, 42), k2 = g.generate_key_poses(feats, 42);
  const auto k3 = g.generate_key_poses(feats, 43);
  ASSERT_EQ(k1.raw.size(), 12u);
  EXPECT_EQ(k1.raw, k2.raw);
  EXPECT_NE(k1.raw, k3.raw) << "another seed must give another dance";
  EXPECT_TRUE(noise_for_seed(9, 6).equal(noise_for_seed(9, 6)));
}

TEST(model_test, save_load_gives_identical_outputs) {
  test::TempDir dir;
  Model m = Model::create(tiny_model(), true, 12);
  randomize_state(*m.stage1, 1);
  randomize_state(*m.stage2, 2);
  save_model_file(dir / "m.dfm", m);
  Model back = load_model_file(dir / "m.dfm");
  EXPECT_EQ(to_json_text(back.config), to_json_text(m.config));
  ASSERT_TRUE(back.has_discriminators());
  auto ta = m.named_tensors(), tb = back.named_tensors();
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) EXPECT_TRUE(ta[i].second.equal(tb[i].second)) << ta[i].first;
  Generator g1(to_model_file(m)), g2(dir / "m.dfm");
  const auto beats = random_features(9, 2), segs = random_features(8, 3);
  const auto k1 = g1.generate_key_poses(beats, 5), k2 = g2.generate_key_poses(beats, 5);
  EXPECT_EQ(k1.raw, k2.raw);
  EXPECT_EQ(g1.generate_curve_params(segs, k1.poses, 5), g2.generate_curve_params(segs, k2.poses, 5));
}

TEST(model_test, one_batch_overfit_drives_the_loss_down_100x) {
  for (Task task : {Task::kKeyPoses, Task::kCurves}) {
    // The per-joint heads must be able to fit the batch: F + 1 >= the number of steps.
    NetConfig c = tiny(task);
    c.joint_features = 16;
    at::manual_seed(14);
    DanTrans net(c);
    net->train();
    Inputs in = random_inputs(c, 2, 6, 15);
    Tensor dec_in = net->decoder_input(shift_right(in.targets), in.kp);
    torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(3e-3));
    double first = 0, last = 0;
    int step = 0;
    for (; step < 400; ++step) {
      opt.zero_grad();
      Tensor loss = (net->forward(in.x, dec_in, in.z) - in.targets).pow(2).mean();
      loss.backward();
      opt.step();
      if (step == 0) first = loss.item<double>();
      last = loss.item<double>();
      if (last < first / 150) break;
    }
    EXPECT_LT(last, first / 100) << to_string(task) << ": first " << first << ", last " << last;
    RecordProperty(to_string(task) + "_steps", step);
    std::printf("overfit %s: loss %.4g -> %.4g in %d Adam steps\n", to_string(task).c_str(), first, last, step);
  }
}

TEST(model_test, discriminator_gives_one_logit_per_sequence) {
  const NetConfig c = tiny(Task::kCurves);
  at::manual_seed(16);
  Discriminator d(c);
  Inputs in = random_inputs(c, 3, 6, 17);
  Tensor logits = d->forward(in.x, in.targets);
  EXPECT_EQ(logits.sizes().vec(), (std::vector<int64_t>{3}));
  logits.sum().backward();
  EXPECT_GT(d->p1->weight.grad().abs().sum().item<double>(), 0);
  EXPECT_GT(d->m1->weight.grad().abs().sum().item<double>(), 0);
}

TEST(bench_test, tiny_bench_reports_positive_figures) {
  BenchOptions o;
  o.size = "tiny";
  o.beats = 12;
  o.repeats = 1;
  o.matmul_n = 256;
  const BenchReport r = run_model_bench(o);
  EXPECT_GT(r.matmul_gflops, 0);
  EXPECT_GT(r.stage1.ms_per_step, 0);
  EXPECT_GT(r.stage1.runtime_ms_per_step, 0);
  EXPECT_GT(r.stage2.runtime_ms_per_step, 0);
  EXPECT_GT(r.stage2.flops_per_step, r.stage1.flops_per_step);
  EXPECT_GT(r.stage1.parameters, 0);
  EXPECT_NE(r.to_text().find("matmul rate"), std::string::npos);
}

TEST(bench_test, cli_bench_model_runs_and_rejects_a_bad_size) {
  if (std::getenv("DANCEFORMER_BIN") == nullptr) GTEST_SKIP() << "DANCEFORMER_BIN is not set (run through ctest)";
  const auto ok = test::run_cli({"bench", "model", "--size", "tiny", "--beats", "4", "--repeats", "1"});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.out.find("1 beat"), std::string::npos) << ok.out;
  EXPECT_NE(ok.out.find("share_of_matmul"), std::string::npos) << ok.out;
  const auto bad = test::run_cli({"bench", "model", "--size", "huge"});
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
}


// ---------------------------------------------------------------- Torch-free runtime = LibTorch

// The networks' tensors are exactly model_tensor_specs, both ways (a spec the modules lack, or a
// module tensor without a spec, fails to_model_file(...).validate or model_from_file).
TEST(runtime_equivalence_test, specs_match_the_libtorch_modules_for_every_variant) {
  for (const NetConfig& c : all_variants()) {
    for (Attention a : {Attention::kLearned, Attention::kGlobal, Attention::kGaussian, Attention::kLocal}) {
      ModelConfig m;
      m.kind = c.task == Task::kCurveToFrames ? ModelKind::kCurveToFrames : ModelKind::kDanceformer;
      m.stage1 = c.task == Task::kCurves ? tiny(Task::kKeyPoses, c.variant, a) : c;
      m.stage1.attention = a;
      m.stage2 = c.task == Task::kCurves ? c : tiny(Task::kCurves, c.variant, a);
      m.stage2.attention = a;
      const Model torch_model = Model::create(m, true, 3);
      const ModelFile f = to_model_file(torch_model);
      EXPECT_NO_THROW(f.validate("specs")) << name_of(c) << " " << to_string(a);
      EXPECT_EQ(static_cast<std::int64_t>(f.tensors.size()), static_cast<std::int64_t>(model_tensor_specs(m, true).size()));
      EXPECT_EQ(parameter_count(net_tensor_specs(m.stage1, "stage1.")), torch_model.stage1->parameter_count());
      // And back: a Torch-free random file loads into the modules.
      EXPECT_NO_THROW(model_from_file(random_model_file(m, true, 4), "random")) << name_of(c);
    }
  }
}

// The Torch-free runtime generates what DanTrans::generate generates (eval mode, the same
// weights, random learned biases and BatchNorm statistics), for every variant and mask, over
// more steps than one 64-step chunk and the window.
TEST(runtime_equivalence_test, runtime_generation_equals_libtorch_generation) {
  for (const NetConfig& base : all_variants()) {
    for (Attention a : {Attention::kLearned, Attention::kGlobal, Attention::kGaussian, Attention::kLocal}) {
      NetConfig c = base;
      c.attention = a;
      DanTrans net(c);
      randomize_state(*net, 7);
      net->eval();
      const int64_t t = 70;
      Inputs in = random_inputs(c, 1, t, 8);
      const Tensor ref = net->generate(in.x, in.z, in.kp).contiguous();
      ModelConfig mc;
      mc.kind = ModelKind::kCurveToFrames;  // one network, named stage1.
      mc.stage1 = c;
      Model holder;
      holder.config = mc;
      holder.stage1 = net;
      const ModelFile f = to_model_file(holder);
      const NetRuntime rt(c, ModelView::of_unchecked(f), "stage1.");
      const Tensor x = in.x.contiguous(), z = in.z.contiguous();
      const Tensor kp = in.kp.defined() ? in.kp.contiguous() : Tensor();
      const std::vector<float> y = rt.generate(x.data_ptr<float>(), t, z.data_ptr<float>(),
                                               kp.defined() ? kp.data_ptr<float>() : nullptr);
      ASSERT_EQ(static_cast<int64_t>(y.size()), ref.numel());
      const float* r = ref.data_ptr<float>();
      double worst = 0, scale = 0;
      for (size_t i = 0; i < y.size(); ++i) {
        worst = std::max(worst, static_cast<double>(std::abs(y[i] - r[i])));
        scale = std::max(scale, static_cast<double>(std::abs(r[i])));
      }
      EXPECT_GT(scale, 1e-3) << name_of(c) << ": outputs are all near zero, the comparison would be empty";
      EXPECT_LT(worst, 2e-4 * std::max(1.0, scale)) << name_of(c) << " max |runtime - libtorch| = " << worst;
    }
  }
}

// The shipped model: both engines give the same key poses and curve parameters for the same
// song features and seed (Generator on the runtime vs the LibTorch modules).
// LibTorch: features normalised as the generator does (model/generator.h), [1, T, 53].
// Raw features as the generator feeds them: standardised over the song for a song-scoped model,
// then by the model's statistics.
Tensor normalised(std::vector<audio::StepFeatures> v, const FeatureStats& st, FeatureScope scope) {
  if (scope == FeatureScope::kSong && !v.empty())
    standardise_over_song(v.front().data(), static_cast<int64_t>(v.size()), audio::kStepFeatureDim,
                          kSongStandardisedStepDims);
  Tensor x = at::empty({1, static_cast<int64_t>(v.size()), audio::kStepFeatureDim});
  for (size_t i = 0; i < v.size(); ++i)
    for (int d = 0; d < audio::kStepFeatureDim; ++d)
      x[0][static_cast<int64_t>(i)][d] = st.mean.empty() ? v[i][d] : (v[i][d] - st.mean[d]) / st.std[d];
  return x;
}

// The generator maps the networks' normalised outputs back (config.h targets1 / targets2) and
// gives stage 2 normalised key poses: the statistics as tensors (identity when absent).
Tensor stats(const FeatureStats& st, int dim, bool mean) {
  if (st.mean.empty()) return mean ? at::zeros({dim}) : at::ones({dim});
  const auto& v = mean ? st.mean : st.std;
  return at::tensor(at::ArrayRef<float>(v.data(), v.size()));
}

double max_diff(const Tensor& y, const nlohmann::json& want) {
  double worst = 0;
  for (size_t i = 0; i < want.size(); ++i)
    for (size_t k = 0; k < want[i].size(); ++k)
      worst = std::max(worst, std::abs(y[static_cast<int64_t>(i)][static_cast<int64_t>(k)].item<double>() -
                                       want[i][k].get<double>()));
  return worst;
}

// The golden values of tests/model (the runtime's, committed) are LibTorch's values too.
TEST(runtime_equivalence_test, golden_micro_model_values_are_the_libtorch_values) {
  const auto dir = std::filesystem::path(test::source_dir()) / "tests" / "model" / "data";
  Model m = load_model_file(dir / "micro.dfm");
  const auto want = nlohmann::json::parse(read_file_text(dir / "micro_expected.json"));
  const auto& c = m.config;
  const Tensor m1 = stats(c.targets1, kKeyPoseDim, true), s1 = stats(c.targets1, kKeyPoseDim, false);
  const Tensor m2 = stats(c.targets2, kCurveParamDim, true), s2 = stats(c.targets2, kCurveParamDim, false);
  const Tensor z1 = noise_for_seed(test::kGoldenSeed, c.stage1.noise_dim);
  const auto beats = test::golden_step_features(test::kGoldenBeats, 5);
  const Tensor y1 = m.stage1->generate(normalised(beats, c.stats1, c.feature_scope), z1) * s1 + m1;
  EXPECT_LT(max_diff(y1[0], want["key_poses"]), 1e-4) << "stage 1";
  // Stage 2 on the committed key poses, as the generator feeds them (decoded, encoded, normalised).
  Tensor kp = at::empty({1, test::kGoldenBeats, kKeyPoseDim});
  for (int i = 0; i < test::kGoldenBeats; ++i) {
    KeyPoseVector raw;
    for (int k = 0; k < kKeyPoseDim; ++k) raw[k] = want["key_poses"][i][k].get<float>();
    const KeyPoseVector v = encode_key_pose(decode_key_pose(raw, c.key_pose_frame), c.key_pose_frame, c.rotation_signs);
    for (int k = 0; k < kKeyPoseDim; ++k) kp[0][i][k] = v[k];
  }
  kp = (kp - m1) / s1;
  const auto segs = test::golden_step_features(test::kGoldenBeats - 1, 6);
  const Tensor z2 = noise_for_seed(stage2_seed(test::kGoldenSeed), c.stage2.noise_dim);
  const Tensor y2 = m.stage2->generate(normalised(segs, c.stats2, c.feature_scope), z2, kp) * s2 + m2;
  EXPECT_LT(max_diff(y2[0], want["curve_params"]), 1e-4) << "stage 2";
  const auto long_beats = test::golden_step_features(test::kGoldenLongBeats, 8);
  const Tensor yl = m.stage1->generate(normalised(long_beats, c.stats1, c.feature_scope), z1) * s1 + m1;
  EXPECT_LT(max_diff(yl[0].narrow(0, test::kGoldenLongBeats - 1, 1), nlohmann::json::array({want["long_last_key_pose"]})), 1e-4)
      << "stage 1, the last of " << test::kGoldenLongBeats << " steps";
}

TEST(runtime_equivalence_test, shipped_model_gives_the_same_dance_on_both_engines) {
  const auto path = std::filesystem::path(test::source_dir()) / "models" / "danceformer-default.dfm";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent";
  const Generator gen(path);
  Model m = load_model_file(path);
  const auto beats = random_features(40, 21), segs = random_features(39, 22);
  const auto keys = gen.generate_key_poses(beats, 3);
  const Tensor m1 = stats(m.config.targets1, kKeyPoseDim, true), s1 = stats(m.config.targets1, kKeyPoseDim, false);
  const Tensor m2 = stats(m.config.targets2, kCurveParamDim, true), s2 = stats(m.config.targets2, kCurveParamDim, false);
  const Tensor y1 = (m.stage1->generate(normalised(beats, m.config.stats1, m.config.feature_scope), noise_for_seed(3, m.config.stage1.noise_dim)) * s1 + m1).contiguous();
  double worst = 0;
  for (size_t i = 0; i < keys.raw.size(); ++i)
    for (int k = 0; k < kKeyPoseDim; ++k)
      worst = std::max(worst, static_cast<double>(std::abs(keys.raw[i][k] - y1[0][static_cast<int64_t>(i)][k].item<float>())));
  EXPECT_LT(worst, 1e-4) << "stage 1 max difference";
  const auto params = gen.generate_curve_params(segs, keys.poses, 3, false);
  Tensor kp = at::empty({1, 40, kKeyPoseDim});
  for (int i = 0; i < 40; ++i) {
    const KeyPoseVector v = encode_key_pose(keys.poses[i], m.config.key_pose_frame, m.config.rotation_signs);
    for (int k = 0; k < kKeyPoseDim; ++k) kp[0][i][k] = v[k];
  }
  kp = (kp - m1) / s1;
  // Stage 2 is autoregressive over 39 segments with 693 fed-back values each: float rounding
  // differences grow along the sequence in either engine. The reference is therefore LibTorch in
  // double precision; the runtime (float) must be as close to it as LibTorch in float is.
  const Tensor seg_x = normalised(segs, m.config.stats2, m.config.feature_scope);
  const Tensor z2 = noise_for_seed(stage2_seed(3), m.config.stage2.noise_dim);
  const Tensor y2 = (m.stage2->generate(seg_x, z2, kp) * s2 + m2).contiguous();
  m.stage2->to(at::kDouble);
  const Tensor y2d = (m.stage2->generate(seg_x.to(at::kDouble), z2.to(at::kDouble), kp.to(at::kDouble)) *
                          s2.to(at::kDouble) + m2.to(at::kDouble)).contiguous();
  double err_torch = 0, err_runtime = 0;
  for (size_t i = 0; i < params.size(); ++i)
    for (int k = 0; k < kCurveParamDim; ++k) {
      const double ref = y2d[0][static_cast<int64_t>(i)][k].item<double>();
      err_torch = std::max(err_torch, std::abs(y2[0][static_cast<int64_t>(i)][k].item<float>() - ref));
      err_runtime = std::max(err_runtime, std::abs(params[i][k] - ref));
    }
  std::printf("stage 2 max |error| against LibTorch in double: runtime %g, LibTorch float %g\n", err_runtime,
              err_torch);
  EXPECT_LT(err_runtime, std::max(1e-4, 3 * err_torch)) << "stage 2: the runtime drifts more than LibTorch float";
}

}  // namespace
}  // namespace df::nn

// Tests of the DanTrans networks, the model file and the generator (tiny configs: seconds).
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
#include "model/bench.h"
#include "model/config.h"
#include "model/dantrans.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace df::model {
namespace {

NetConfig tiny(Task task, Variant v = Variant::kKpm, Attention a = Attention::kLearned) {
  NetConfig c = default_net_config(task, "tiny");
  c.variant = v;
  c.attention = a;
  c.dropout = 0;
  return c;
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
  return v;
}

std::string name_of(const NetConfig& c) {
  return to_string(c.task) + "/" + to_string(c.variant) + "/" + to_string(c.attention);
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
      Tensor tf = net->forward(in.x, net->decoder_input(shift_right(gen), in.kp), in.z);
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
  FkIkBlock block(6);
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

ModelConfig tiny_model() {
  ModelConfig m;
  m.stage1 = tiny(Task::kKeyPoses);
  m.stage2 = tiny(Task::kCurves);
  m.stats1.mean.assign(53, 0.1f);
  m.stats1.std.assign(53, 2.0f);
  m.stats2.mean.assign(53, -0.2f);
  m.stats2.std.assign(53, 0.5f);
  m.notes = "unit test";
  return m;
}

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
  Generator g(std::make_shared<Model>(a));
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
  Generator g1(std::make_shared<Model>(m)), g2(dir / "m.dfm");
  const auto beats = random_features(9, 2), segs = random_features(8, 3);
  const auto k1 = g1.generate_key_poses(beats, 5), k2 = g2.generate_key_poses(beats, 5);
  EXPECT_EQ(k1.raw, k2.raw);
  EXPECT_EQ(g1.generate_curve_params(segs, k1.poses, 5), g2.generate_curve_params(segs, k2.poses, 5));
}

void expect_model_error(const std::filesystem::path& p, const std::string& needle) {
  try {
    load_model_file(p);
    ADD_FAILURE() << p << " was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kModel) << e.what();
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

void write_bytes(const std::filesystem::path& p, const std::vector<std::uint8_t>& b) {
  write_file_atomic(p, std::string(b.begin(), b.end()));
}

// Re-packs a file with a replaced config and a correct checksum (a consistent-looking file whose
// weights do not match its config).
std::vector<std::uint8_t> with_config(const std::vector<std::uint8_t>& in, const ModelConfig& cfg) {
  std::uint64_t h = 0;
  std::memcpy(&h, in.data() + 16, 8);
  auto header = nlohmann::json::parse(in.begin() + 24, in.begin() + 24 + static_cast<std::ptrdiff_t>(h));
  header["config"] = nlohmann::json::parse(to_json_text(cfg));
  const std::string text = header.dump();
  std::vector<std::uint8_t> out(in.begin(), in.begin() + 16);
  const std::uint64_t n = text.size();
  out.insert(out.end(), reinterpret_cast<const std::uint8_t*>(&n), reinterpret_cast<const std::uint8_t*>(&n) + 8);
  out.insert(out.end(), text.begin(), text.end());
  out.insert(out.end(), in.begin() + 24 + static_cast<std::ptrdiff_t>(h), in.end() - 4);
  const std::uint32_t crc = crc32(out.data(), out.size());
  out.insert(out.end(), reinterpret_cast<const std::uint8_t*>(&crc), reinterpret_cast<const std::uint8_t*>(&crc) + 4);
  return out;
}

TEST(model_test, refuses_wrong_truncated_and_mismatched_files) {
  test::TempDir dir;
  const auto good = model_to_bytes(Model::create(tiny_model(), false, 13));
  write_bytes(dir / "good.dfm", good);
  EXPECT_NO_THROW(load_model_file(dir / "good.dfm"));

  expect_model_error(dir / "missing.dfm", "missing.dfm");
  write_bytes(dir / "short.dfm", {good.begin(), good.begin() + 10});
  expect_model_error(dir / "short.dfm", "truncated");
  write_bytes(dir / "cut.dfm", {good.begin(), good.end() - 100});
  expect_model_error(dir / "cut.dfm", "truncated");
  auto longer = good;
  longer.push_back(0);
  write_bytes(dir / "long.dfm", longer);
  expect_model_error(dir / "long.dfm", "unexpected bytes");
  auto magic = good;
  magic[0] = 'X';
  write_bytes(dir / "magic.dfm", magic);
  expect_model_error(dir / "magic.dfm", "wrong magic");
  auto version = good;
  version[8] = 2;
  write_bytes(dir / "version.dfm", version);
  expect_model_error(dir / "version.dfm", "version 2");
  auto flipped = good;
  flipped[good.size() - 50] ^= 0x40;
  write_bytes(dir / "flipped.dfm", flipped);
  expect_model_error(dir / "flipped.dfm", "checksum");
  ModelConfig other = tiny_model();
  other.stage2.joint_features = 6;
  write_bytes(dir / "mismatch.dfm", with_config(good, other));
  expect_model_error(dir / "mismatch.dfm", "mismatched weights");
  ModelConfig bad = tiny_model();
  bad.stage1.window = 4;
  write_bytes(dir / "badcfg.dfm", with_config(good, bad));
  expect_model_error(dir / "badcfg.dfm", "window");
  // A small file whose config asks for huge networks is refused before anything is allocated
  // (d 8192, 64 encoder layers, feed-forward 65536: tens of GB if Model::create ran).
  ModelConfig huge = tiny_model();
  huge.stage1.d_model = 8192;
  huge.stage1.n_enc = 64;
  huge.stage1.enc_ff = 65536;
  write_bytes(dir / "huge.dfm", with_config(good, huge));
  expect_model_error(dir / "huge.dfm", "need at least");
  write_bytes(dir / "sane.dfm", with_config(good, tiny_model()));
  EXPECT_NO_THROW(load_model_file(dir / "sane.dfm")) << "the re-packer itself keeps good files good";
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

TEST(generator_test, plain_outputs_are_valid_poses_and_curve_parameters) {
  Generator g(std::make_shared<Model>(Model::create(tiny_model(), false, 18)));
  const auto beats = random_features(6, 4), segs = random_features(5, 5);
  const auto keys = g.generate_key_poses(beats, 1);
  ASSERT_EQ(keys.poses.size(), 6u);
  for (const auto& p : keys.poses)
    for (const auto& q : p.local_rotations) EXPECT_NEAR(motion::norm(q), 1.0, 1e-9);
  EXPECT_EQ(keys.poses[2].root_translation_m.x, static_cast<double>(keys.raw[2][0]));
  const auto curves = g.generate_curve_params(segs, keys.poses, 1);
  ASSERT_EQ(curves.size(), 5u);
  for (const auto& cp : curves) {
    for (int k = 0; k < kNumCurves; ++k) {
      const float* p = cp.data() + 7 * k;
      for (int i : {0, 1, 2}) EXPECT_LE(std::abs(p[i]), 1.0f);
      EXPECT_GE(p[3], kMinU);
      EXPECT_GE(p[5] - p[3], kMinU - 1e-6f);
      EXPECT_LE(p[5], 1 - kMinU);
    }
  }
  EXPECT_TRUE(g.generate_key_poses({}, 1).poses.empty());
  try {
    g.generate_curve_params(segs, keys.poses, 1);
    g.generate_curve_params(segs, {keys.poses.begin(), keys.poses.end() - 1}, 1);
    ADD_FAILURE() << "a key pose short was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
  }
  auto nan_beats = beats;
  nan_beats[3][7] = std::nanf("");
  EXPECT_THROW(g.generate_key_poses(nan_beats, 1), Error);
}

TEST(generator_test, curve_to_frames_baseline_predicts_one_pose_per_frame) {
  ModelConfig m;
  m.kind = "curve_to_frames";
  m.stage1 = tiny(Task::kCurveToFrames, Variant::kLinear);
  m.stage1.input_dim = audio::kFrameFeatureDim;
  Generator g(std::make_shared<Model>(Model::create(m, false, 19)));
  std::vector<FrameFeatures> framewise(87);
  for (size_t i = 0; i < framewise.size(); ++i) framewise[i].fill(static_cast<float>(i % 5));
  const auto win = curve_to_frames_features(framewise, 22050.0 / 512, 2.0);
  ASSERT_EQ(win.size(), 121u);  // 2 s at 60 fps, both ends
  EXPECT_EQ(g.generate_frames(win, 3).size(), 121u);
  EXPECT_THROW(g.generate_key_poses(random_features(3, 1), 1), Error);
  std::vector<FrameFeatures> constant(50);
  for (auto& f : constant) f.fill(2.5f);
  for (const auto& f : curve_to_frames_features(constant, 43.0, 1.0)) EXPECT_NEAR(f[10], 2.5f, 1e-5);
}

TEST(formats_test, key_pose_vectors_round_trip) {
  motion::Pose p;
  p.root_translation_m = {0.1, 0.9, -0.3};
  p.local_rotations[1] = motion::from_axis_angle({0.3, 0.2, -0.1});
  p.local_rotations[16] = motion::from_axis_angle({0, 0, 1.2});
  const KeyPoseVector v = encode_key_pose(p);
  EXPECT_FLOAT_EQ(v[0], 0.1f);
  EXPECT_FLOAT_EQ(v[1], 0.9f);
  const motion::Pose back = decode_key_pose(v);
  EXPECT_TRUE(test::near(back.root_translation_m, p.root_translation_m, 1e-6));
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_TRUE(test::same_rotation(back.local_rotations[j], p.local_rotations[j], 1e-6));
  const auto world = motion::forward_kinematics(motion::smpl_skeleton(), p);
  EXPECT_NEAR(v[7 * 4 + 1], world.positions_m[4].y - world.positions_m[0].y, 1e-6);
}

TEST(config_test, json_round_trip_and_validation) {
  ModelConfig m = default_model_config("paper");
  m.stage1.attention = Attention::kGaussian;
  m.stage2.variant = Variant::kGnn;
  const ModelConfig back = model_config_from_json_text(to_json_text(m), "t");
  EXPECT_EQ(to_json_text(back), to_json_text(m));
  EXPECT_EQ(back.stage1.d_model, 256);
  EXPECT_EQ(back.stage1.joint_features, 64);
  EXPECT_EQ(back.stage1.n_dec, 6);
  NetConfig c = default_net_config(Task::kKeyPoses);
  c.enc_heads = 3;
  EXPECT_THROW(c.validate(), Error);
  EXPECT_THROW(net_config_from_json_text(R"({"bogus": 1})", "t"), Error);
  EXPECT_THROW(net_config_from_json_text(R"({"attention": "nope"})", "t"), Error);
  EXPECT_THROW(default_net_config(Task::kKeyPoses, "huge"), Error);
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

}  // namespace
}  // namespace df::model

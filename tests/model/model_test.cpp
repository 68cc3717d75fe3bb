// Tests of the Torch-free model stage: config, value formats, the model file and its checks,
// the inference runtime and the generator (tiny configs: milliseconds). The runtime's equality
// with the LibTorch networks is tested in tests/nn (LibTorch builds).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "model/config.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "model/runtime.h"
#include "motion/skeleton.h"
#include "model_fixtures.h"
#include "test_util.h"

namespace df::model {
namespace {

NetConfig tiny(Task task, Variant v = Variant::kKpm, Attention a = Attention::kLearned) {
  return test::tiny_net(task, v, a);
}

ModelConfig tiny_model() { return test::tiny_model_config(); }

// Deterministic pseudo-random features in [-2, 2].
std::vector<audio::StepFeatures> random_features(int n, std::uint64_t seed) {
  std::vector<audio::StepFeatures> v(n);
  std::uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1;
  for (auto& f : v)
    for (auto& x : f) {
      s = s * 6364136223846793005ull + 1442695040888963407ull;
      x = static_cast<float>(static_cast<double>(s >> 11) / 9007199254740992.0 * 4 - 2);
    }
  return v;
}

TEST(model_file_test, round_trip_keeps_every_value_and_the_config) {
  test::TempDir dir;
  const ModelFile m = random_model_file(tiny_model(), true, 3);
  write_model_file(dir / "m.dfm", m);
  const ModelFile back = read_model_file(dir / "m.dfm");
  EXPECT_EQ(to_json_text(back.config), to_json_text(m.config));
  EXPECT_TRUE(back.discriminators);
  ASSERT_EQ(back.tensors.size(), m.tensors.size());
  for (size_t i = 0; i < m.tensors.size(); ++i) {
    EXPECT_EQ(back.tensors[i].name, m.tensors[i].name);
    EXPECT_EQ(back.tensors[i].shape, m.tensors[i].shape);
    EXPECT_EQ(back.tensors[i].values, m.tensors[i].values) << m.tensors[i].name;
  }
  // Another seed, other weights; the same seed, the same file.
  EXPECT_EQ(model_file_to_bytes(random_model_file(tiny_model(), true, 3)), model_file_to_bytes(m));
  EXPECT_NE(model_file_to_bytes(random_model_file(tiny_model(), true, 4)), model_file_to_bytes(m));
}

TEST(model_file_test, shipped_model_loads_with_its_exact_tensor_list) {
  const auto path = test::source_dir() / "models" / "danceformer-default.dfm";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent";
  const ModelFile f = read_model_file(path);
  EXPECT_EQ(f.tensors.size(), model_tensor_specs(f.config, f.discriminators).size());
  const Generator g(path);
  EXPECT_GT(g.parameter_count(1), 100000);
  EXPECT_GT(g.parameter_count(2), 100000);
}

void expect_model_error(const std::filesystem::path& p, const std::string& needle) {
  try {
    read_model_file(p);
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
  const auto good = model_file_to_bytes(random_model_file(tiny_model(), false, 13));
  write_bytes(dir / "good.dfm", good);
  EXPECT_NO_THROW(read_model_file(dir / "good.dfm"));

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
  // (d 8192, 64 encoder layers, feed-forward 65536: tens of GB if the networks were built; the
  // exact tensor list of the config is compared with the file's, docs/HARDENING.md F3). The same
  // for a huge decoder, which the earlier encoder-only bound missed.
  ModelConfig huge = tiny_model();
  huge.stage1.d_model = 8192;
  huge.stage1.n_enc = 64;
  huge.stage1.enc_ff = 65536;
  write_bytes(dir / "huge.dfm", with_config(good, huge));
  expect_model_error(dir / "huge.dfm", "the file holds");
  ModelConfig huge_dec = tiny_model();
  huge_dec.stage2.joint_features = 4096;
  huge_dec.stage2.n_dec = 64;
  write_bytes(dir / "huge_dec.dfm", with_config(good, huge_dec));
  expect_model_error(dir / "huge_dec.dfm", "the file holds");
  // Right size, wrong names or shapes; a non-finite weight.
  ModelFile renamed = random_model_file(tiny_model(), false, 13);
  renamed.tensors[3].name += "x";
  write_bytes(dir / "renamed.dfm", model_file_to_bytes(renamed));
  expect_model_error(dir / "renamed.dfm", "mismatched weights");
  ModelFile nan = random_model_file(tiny_model(), false, 13);
  nan.tensors[5].values[0] = std::nanf("");
  write_bytes(dir / "nan.dfm", model_file_to_bytes(nan));
  expect_model_error(dir / "nan.dfm", "non-finite");
  write_bytes(dir / "sane.dfm", with_config(good, tiny_model()));
  EXPECT_NO_THROW(read_model_file(dir / "sane.dfm")) << "the re-packer itself keeps good files good";
}

// A file with this header text and payload and a correct checksum (any content).
std::vector<std::uint8_t> pack(const std::string& header, const std::vector<std::uint8_t>& payload = {}) {
  std::vector<std::uint8_t> out = {'D', 'F', 'M', 'O', 'D', 'E', 'L', 0x1a, 1, 0, 0, 0, 0, 0, 0, 0};
  const std::uint64_t n = header.size();
  out.insert(out.end(), reinterpret_cast<const std::uint8_t*>(&n), reinterpret_cast<const std::uint8_t*>(&n) + 8);
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), payload.begin(), payload.end());
  const std::uint32_t crc = crc32(out.data(), out.size());
  out.insert(out.end(), reinterpret_cast<const std::uint8_t*>(&crc), reinterpret_cast<const std::uint8_t*>(&crc) + 4);
  return out;
}

// Loader inputs (docs/HARDENING.md): a fuzzer could build that must be
// refused as model errors, not reach undefined behaviour or a crash.
TEST(model_test, refuses_float_integers_deep_nesting_and_wrong_feature_widths) {
  auto expect_refused = [](const std::vector<std::uint8_t>& bytes, const std::string& needle) {
    try {
      model_file_from_bytes(bytes, "t.dfm");
      ADD_FAILURE() << "accepted; wanted '" << needle << "'";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kModel) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  // A tensor shape of 1e30 (a double: converting it to int64 would be undefined behaviour).
  expect_refused(pack(R"({"config": {}, "tensors": [{"name": "x", "shape": [1e30]}]})"), "not an integer");
  // An integer config field given as a double beyond int, or with a fraction.
  EXPECT_THROW(model_config_from_json_text(R"({"stage1": {"window": 1e10}})", "t"), Error);
  EXPECT_THROW(model_config_from_json_text(R"({"stage1": {"d_model": 5.9}})", "t"), Error);
  EXPECT_THROW(model_config_from_json_text(R"({"stage1": {}, "stage3": {}})", "t"), Error);
  // 100 000 nested lists in the header (the config is serialised recursively afterwards).
  std::string deep = R"({"config": )" + std::string(100000, '[') + std::string(100000, ']') + R"(, "tensors": []})";
  expect_refused(pack(deep), "nested deeper");
  // Feature widths other than the generator's (53 per beat / segment, 52 per frame).
  ModelConfig wide = tiny_model();
  wide.stage1.input_dim = 54;
  wide.stats1 = {};
  EXPECT_THROW(wide.validate(), Error);
  ModelConfig narrow = tiny_model();
  narrow.stage2.input_dim = 1;
  narrow.stats2 = {{0.f}, {1.f}};
  EXPECT_THROW(narrow.validate(), Error);
  ModelConfig sharp = tiny_model();
  sharp.stage1.attention = Attention::kGaussian;
  sharp.stage1.gaussian_sigma = 1e-20;  // -1 / (2 sigma^2) overflows float: NaN biases
  EXPECT_THROW(sharp.validate(), Error);
}

TEST(generator_test, plain_outputs_are_valid_poses_and_curve_parameters) {
  Generator g(random_model_file(tiny_model(), false, 18));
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

TEST(generator_test, a_mapped_model_reads_its_stored_weights_in_place_and_gives_the_dance_of_a_copy) {
  // The same model from a file (mapped: the stored tensors read in place, the derived ones
  // copied) and from memory (every tensor copied): the same outputs, also after the mapped
  // file's pages of the derived tensors have been released (read back from the file if read).
  test::TempDir dir;
  const ModelFile m = random_model_file(tiny_model(), false, 21);
  write_model_file(dir / "m.dfm", m);
  const Generator mapped(dir / "m.dfm"), copied(m, "memory");
  EXPECT_TRUE(ModelView::open(dir / "m.dfm").mapped());
  EXPECT_FALSE(ModelView::of(m, "memory").mapped());
  const auto beats = random_features(9, 6), segs = random_features(8, 7);
  auto outputs = [&](const Generator& g) {
    const auto k = g.generate_key_poses(beats, 3);
    return std::make_pair(k.raw, g.generate_curve_params(segs, k.poses, 3));
  };
  const auto a = outputs(copied), b = outputs(mapped);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  mapped.release_derived();
  copied.release_derived();  // nothing of its own to release
  const auto c = outputs(mapped), d = outputs(copied);
  EXPECT_EQ(a.first, c.first);
  EXPECT_EQ(a.second, c.second);
  EXPECT_EQ(a.first, d.first);
  // What each holds of its own: the mapped one only the derived tensors (the shipped model: 43 %
  // of its weights, the transposed and the folded ones), the in-memory one every weight.
  std::size_t weight_bytes = 0;
  for (const auto& t : m.tensors) weight_bytes += t.values.size() * sizeof(float);
  // (the in-memory one: every weight but the BatchNorm statistics, which are folded in)
  EXPECT_GT(copied.own_weight_bytes(), weight_bytes * 8 / 10);
  EXPECT_LT(mapped.own_weight_bytes(), copied.own_weight_bytes() * 8 / 10)
      << mapped.own_weight_bytes() << " of " << copied.own_weight_bytes();
  // The shipped model's derived tensors span whole pages (128 KiB and more each).
  const auto shipped_path = test::source_dir() / "models" / "danceformer-default.dfm";
  const Generator shipped(shipped_path);
  const ModelFile shipped_file = read_model_file(shipped_path);
  std::size_t shipped_bytes = 0;
  for (const auto& t : shipped_file.tensors) shipped_bytes += t.values.size() * sizeof(float);
  EXPECT_LT(shipped.own_weight_bytes(), shipped_bytes / 2);
  EXPECT_GT(shipped.own_weight_bytes(), shipped_bytes / 3);
  const auto before = outputs(shipped);
  shipped.release_derived();
  const auto after = outputs(shipped);
  EXPECT_EQ(before.first, after.first);
  EXPECT_EQ(before.second, after.second);
}

TEST(generator_test, curve_to_frames_baseline_predicts_one_pose_per_frame) {
  ModelConfig m;
  m.kind = ModelKind::kCurveToFrames;
  m.stage1 = tiny(Task::kCurveToFrames, Variant::kLinear);
  m.stage1.input_dim = audio::kFrameFeatureDim;
  Generator g(random_model_file(m, false, 19));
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

TEST(generator_test, target_statistics_map_outputs_back_and_hold_the_offsets) {
  // The same weights with and without target statistics: stage 1's outputs are the raw ones
  // times std plus mean; stage 2's offsets d1 / d2 stay within the labels' mean +- 3 std.
  ModelConfig raw_cfg = tiny_model();
  ModelFile raw_file = random_model_file(raw_cfg, false, 21);
  ModelFile norm_file = raw_file;
  norm_file.config.targets1.mean.assign(kKeyPoseDim, 0.5f);
  norm_file.config.targets1.std.assign(kKeyPoseDim, 2.0f);
  norm_file.config.targets2.mean.assign(kCurveParamDim, 0.f);
  norm_file.config.targets2.std.assign(kCurveParamDim, 1.f);
  for (int c = 0; c < kNumCurves; ++c)
    for (int k : {4, 6}) norm_file.config.targets2.std[7 * c + k] = 1e-3f;  // d labels within +-3 mm
  const Generator raw(raw_file), norm(norm_file);
  const auto beats = random_features(7, 2), segs = random_features(6, 3);
  const auto a = raw.generate_key_poses(beats, 4), b = norm.generate_key_poses(beats, 4);
  for (int i = 0; i < 7; ++i)
    for (int k : {0, 1, 50, 167}) EXPECT_NEAR(b.raw[i][k], a.raw[i][k] * 2.0f + 0.5f, 1e-5) << i << " " << k;
  double worst_d = 0, widest_d = 0;
  for (const auto& cp : norm.generate_curve_params(segs, b.poses, 4))
    for (int c = 0; c < kNumCurves; ++c)
      for (int k : {4, 6}) worst_d = std::max(worst_d, static_cast<double>(std::abs(cp[7 * c + k])));
  for (const auto& cp : raw.generate_curve_params(segs, b.poses, 4))
    for (int c = 0; c < kNumCurves; ++c)
      for (int k : {4, 6}) widest_d = std::max(widest_d, static_cast<double>(std::abs(cp[7 * c + k])));
  EXPECT_LE(worst_d, 3e-3 + 1e-7);
  EXPECT_GT(widest_d, 3e-3);  // the raw network's offsets do go beyond: the clamp is what holds them
}

TEST(generator_test, the_offset_gain_scales_stage_twos_offsets_about_the_labels_mean) {
  // EnergyCalibration::offset_gain: every d1 / d2 moves away from the labels' mean by the gain,
  // then the labels' +- 3 std hold it; nothing else changes. Without a calibration (pairs 0) or
  // without label statistics the field is refused.
  ModelFile one = random_model_file(tiny_model(), false, 23);
  one.config.targets1.mean.assign(kKeyPoseDim, 0.f);
  one.config.targets1.std.assign(kKeyPoseDim, 1.f);
  one.config.targets2.mean.assign(kCurveParamDim, 0.01f);
  one.config.targets2.std.assign(kCurveParamDim, 1.f);
  for (int c = 0; c < kNumCurves; ++c) one.config.targets2.std[7 * c + 6] = 1e-3f;  // d2 within 0.01 +- 3 mm
  one.config.energy.pairs = 3;
  ModelFile two = one;
  two.config.energy.offset_gain = 2;
  // The coarse grids' gain acts on segments of every k > 1-th beat only, the other on every beat.
  ModelFile coarse = one;
  coarse.config.energy.coarse_offset_gain = 2;
  {
    const Generator gc(coarse), gt(two), g(one);
    const auto segs = random_features(6, 5);
    const auto keys = g.generate_key_poses(random_features(7, 6), 4).poses;
    EXPECT_EQ(gc.generate_curve_params(segs, keys, 4, true, 1), g.generate_curve_params(segs, keys, 4, true, 1));
    EXPECT_EQ(gc.generate_curve_params(segs, keys, 4, true, 2), gt.generate_curve_params(segs, keys, 4, true, 1));
    EXPECT_NE(gc.generate_curve_params(segs, keys, 4, true, 2), g.generate_curve_params(segs, keys, 4, true, 2));
  }
  ModelConfig off = two.config, unlabelled = two.config;
  off.energy.pairs = 0;
  unlabelled.targets2 = {};
  EXPECT_THROW(off.validate(), Error);
  EXPECT_THROW(unlabelled.validate(), Error);
  const Generator g1(one), g2(two);
  const auto segs = random_features(6, 5);
  const auto keys = g1.generate_key_poses(random_features(7, 6), 4).poses;
  const auto a = g1.generate_curve_params(segs, keys, 4), b = g2.generate_curve_params(segs, keys, 4);
  int scaled = 0, held = 0;
  for (size_t s = 0; s < a.size(); ++s)
    for (int i = 0; i < kCurveParamDim; ++i) {
      if (i % 7 == 4) {  // d1: within 0.01 +- 3
        EXPECT_NEAR(b[s][i] - 0.01f, std::clamp(2 * (a[s][i] - 0.01f), -3.0f, 3.0f), 1e-5) << s << " " << i;
        scaled += std::abs(a[s][i] - 0.01f) > 1e-3f && std::abs(a[s][i] - 0.01f) < 1.4f;
      } else if (i % 7 == 6) {
        EXPECT_LE(std::abs(b[s][i] - 0.01f), 3e-3f + 1e-6f) << s << " " << i;
        held += std::abs(b[s][i] - 0.01f) > 2.9e-3f;
      } else {
        EXPECT_EQ(b[s][i], a[s][i]) << s << " " << i;
      }
    }
  EXPECT_GT(scaled, 0);  // the network's offsets do deviate from the mean (d1 shows the gain)
  EXPECT_GT(held, 0);    // d2: the bound still holds the scaled ones (it would without the gain too)
}

TEST(formats_test, standardise_over_song_gives_each_feature_mean_0_std_1_and_keeps_the_interval) {
  const int n = 40, dim = audio::kStepFeatureDim;
  std::vector<float> x(static_cast<size_t>(n * dim));
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < dim; ++k) x[i * dim + k] = static_cast<float>(k == 3 ? 7.0 : 10.0 * k + (k + 1) * std::sin(0.7 * i + k));
  const std::vector<float> raw = x;
  standardise_over_song(x.data(), n, dim, kSongStandardisedStepDims);
  for (int k = 0; k < dim; ++k) {
    double sum = 0, sq = 0;
    for (int i = 0; i < n; ++i) {
      sum += x[i * dim + k];
      sq += static_cast<double>(x[i * dim + k]) * x[i * dim + k];
    }
    if (k == dim - 1) {  // the beat interval stays in seconds
      for (int i = 0; i < n; ++i) EXPECT_EQ(x[i * dim + k], raw[i * dim + k]);
    } else if (k == 3) {  // constant over the song: 0, not noise
      for (int i = 0; i < n; ++i) EXPECT_EQ(x[i * dim + k], 0.f);
    } else {
      EXPECT_NEAR(sum / n, 0.0, 1e-5) << k;
      EXPECT_NEAR(sq / n, 1.0, 1e-4) << k;
    }
  }
  // An affine change of a feature over the whole song (a louder recording: MFCC 0 and the log
  // energy shift by the same dB in every frame) leaves the standardised values as they were.
  std::vector<float> louder = raw;
  for (int i = 0; i < n; ++i) louder[i * dim + 0] = 2.0f * louder[i * dim + 0] + 12.0f;
  standardise_over_song(louder.data(), n, dim, kSongStandardisedStepDims);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(louder[i * dim + 0], x[i * dim + 0], 1e-4);
}

TEST(generator_test, song_scoped_features_make_the_dance_independent_of_the_recording_level) {
  ModelConfig dataset_cfg = tiny_model();
  dataset_cfg.feature_scope = FeatureScope::kDataset;
  ModelFile dataset_file = random_model_file(dataset_cfg, false, 23);
  ModelFile song_file = dataset_file;
  song_file.config.feature_scope = FeatureScope::kSong;
  const Generator by_dataset(dataset_file), by_song(song_file);
  const auto beats = random_features(9, 6);
  auto louder = beats;
  for (auto& f : louder) {
    f[0] += 6.0f;   // MFCC 0
    f[39] += 6.0f;  // log energy, dB
  }
  const auto a = by_song.generate_key_poses(beats, 2), b = by_song.generate_key_poses(louder, 2);
  const auto c = by_dataset.generate_key_poses(beats, 2), d = by_dataset.generate_key_poses(louder, 2);
  double song_diff = 0, dataset_diff = 0, scope_diff = 0;
  for (int i = 0; i < 9; ++i)
    for (int k = 0; k < kKeyPoseDim; ++k) {
      song_diff = std::max(song_diff, static_cast<double>(std::abs(a.raw[i][k] - b.raw[i][k])));
      dataset_diff = std::max(dataset_diff, static_cast<double>(std::abs(c.raw[i][k] - d.raw[i][k])));
      scope_diff = std::max(scope_diff, static_cast<double>(std::abs(a.raw[i][k] - c.raw[i][k])));
    }
  EXPECT_LT(song_diff, 1e-4);
  EXPECT_GT(dataset_diff, 1e-3);  // the raw features do reach the network
  EXPECT_GT(scope_diff, 1e-3);    // and the scope changes what it is fed
}

TEST(formats_test, key_pose_vectors_round_trip) {
  motion::Pose p;
  p.root_translation_m = {0.1, 0.9, -0.3};
  p.local_rotations[1] = motion::from_axis_angle({0.3, 0.2, -0.1});
  p.local_rotations[16] = motion::from_axis_angle({0, 0, 1.2});
  const KeyPoseVector v = encode_key_pose(p, KeyPoseFrame::kWorld, RotationSigns::kAsGiven);
  EXPECT_FLOAT_EQ(v[0], 0.1f);
  EXPECT_FLOAT_EQ(v[1], 0.9f);
  const motion::Pose back = decode_key_pose(v, KeyPoseFrame::kWorld);
  EXPECT_TRUE(test::near(back.root_translation_m, p.root_translation_m, 1e-6));
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_TRUE(test::same_rotation(back.local_rotations[j], p.local_rotations[j], 1e-6));
  const auto world = motion::forward_kinematics(motion::smpl_skeleton(), p);
  EXPECT_NEAR(v[7 * 4 + 1], world.positions_m[4].y - world.positions_m[0].y, 1e-6);
}

// Hemisphere signs: one rotation, one vector, whichever sign the pose holds (w >= 0 for every
// joint); as given, the pose's own sign. Both decode to the same rotations.
TEST(formats_test, hemisphere_signs_give_one_vector_per_rotation) {
  motion::Pose p;
  p.local_rotations[4] = motion::from_axis_angle({2.1, 0, 0});  // a knee bent 120 degrees
  p.local_rotations[16] = motion::from_axis_angle({0, 0, 1.2});
  motion::Pose n = p;
  for (int j = 0; j < kNumJoints; ++j) n.local_rotations[j] = motion::negated(n.local_rotations[j]);
  for (KeyPoseFrame frame : {KeyPoseFrame::kWorld, KeyPoseFrame::kHeading}) {
    const KeyPoseVector a = encode_key_pose(p, frame, RotationSigns::kHemisphere);
    const KeyPoseVector b = encode_key_pose(n, frame, RotationSigns::kHemisphere);
    for (int k = 0; k < kKeyPoseDim; ++k) EXPECT_NEAR(a[k], b[k], 1e-6) << k;
    for (int j = 0; j < kNumJoints; ++j) EXPECT_GE(b[7 * j + 6], 0.0f) << j;
    const KeyPoseVector given = encode_key_pose(n, frame, RotationSigns::kAsGiven);
    EXPECT_LT(given[7 * 4 + 6], 0.0f);  // the knee's w as the pose holds it
    const motion::Pose back = decode_key_pose(b, frame);
    for (int j = 0; j < kNumJoints; ++j)
      EXPECT_TRUE(test::same_rotation(back.local_rotations[j], p.local_rotations[j], 1e-6)) << j;
  }
}

// The heading frame: the root's rotation comes back, q and -q encode alike, the tilt values do not
// depend on the heading, and joint positions are in the root's heading frame.
TEST(formats_test, heading_frame_key_poses) {
  motion::Pose p;
  p.root_translation_m = {0.4, 0.95, 1.2};
  p.local_rotations[3] = motion::from_axis_angle({-0.5, 0.1, 0.05});
  p.local_rotations[18] = motion::from_axis_angle({0.2, 0.9, 0});
  const motion::Quat tilt = motion::from_axis_angle({0.3, 0, -0.1});
  KeyPoseVector first{};
  for (double heading : {0.0, 1.0, -2.5, 3.1, -3.14159}) {
    p.local_rotations[0] = motion::from_axis_angle({0, heading, 0}) * tilt;
    for (int variant = 0; variant < 4; ++variant) {
      const bool negate = variant % 2 == 1;
      const RotationSigns signs = variant < 2 ? RotationSigns::kAsGiven : RotationSigns::kHemisphere;
      motion::Pose q = p;
      if (negate) q.local_rotations[0] = motion::negated(q.local_rotations[0]);
      const KeyPoseVector v = encode_key_pose(q, KeyPoseFrame::kHeading, signs);
      EXPECT_NEAR(v[4], std::sin(heading), 1e-6) << heading;
      EXPECT_NEAR(v[6], std::cos(heading), 1e-6) << heading;
      if (heading == 0.0 && variant == 0) first = v;
      for (int k : {3, 5}) EXPECT_NEAR(v[k], first[k], 1e-6) << heading << " " << k;  // the tilt
      for (int k = 7; k < kKeyPoseDim; ++k) EXPECT_NEAR(v[k], first[k], 1e-5) << heading << " " << k;
      const motion::Pose back = decode_key_pose(v, KeyPoseFrame::kHeading);
      EXPECT_TRUE(test::near(back.root_translation_m, p.root_translation_m, 1e-6));
      for (int j = 0; j < kNumJoints; ++j)
        EXPECT_TRUE(test::same_rotation(back.local_rotations[j], q.local_rotations[j], 1e-6)) << heading << " " << j;
    }
  }
  // Tilt values: the swing's x, z (the heading-0 quaternion's).
  EXPECT_NEAR(first[3], tilt.x, 1e-6);
  EXPECT_NEAR(first[5], tilt.z, 1e-6);
  // Degenerate inputs decode to valid rotations.
  KeyPoseVector z{};
  z[3] = 2.0f;  // |swing| > 1, heading pair (0, 0)
  const motion::Pose d = decode_key_pose(z, KeyPoseFrame::kHeading);
  EXPECT_NEAR(motion::norm(d.local_rotations[0]), 1.0, 1e-9);
  EXPECT_TRUE(test::same_rotation(d.local_rotations[0], motion::from_axis_angle({3.14159265358979, 0, 0}), 1e-6));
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
  // A string field of the config: present in new models; erased, the value of files written
  // before it; with a bad value, refused.
  const auto without = [&](const std::string& present, const std::string& bad_value) {
    std::string text = to_json_text(m);
    EXPECT_NE(text.find(present), std::string::npos) << text;
    std::string bad = text;
    bad.replace(bad.find(present), present.size(), bad_value);
    EXPECT_THROW(model_config_from_json_text(bad, "t"), Error) << bad_value;
    text.erase(text.find(present), present.size());
    return model_config_from_json_text(text, "t");
  };
  // New models use the heading frame; a file without the field is the world frame.
  EXPECT_EQ(back.key_pose_frame, KeyPoseFrame::kHeading);
  EXPECT_EQ(without(R"("key_pose_frame":"heading",)", R"("key_pose_frame":"body",)").key_pose_frame,
            KeyPoseFrame::kWorld);
  // New models use hemisphere signs; a file without the field, the poses' own.
  EXPECT_EQ(back.rotation_signs, RotationSigns::kHemisphere);
  EXPECT_EQ(without(R"("rotation_signs":"hemisphere",)", R"("rotation_signs":"both",)").rotation_signs,
            RotationSigns::kAsGiven);
  // New models standardise the features over the song; a file without the field, not.
  EXPECT_EQ(back.feature_scope, FeatureScope::kSong);
  EXPECT_EQ(without(R"("feature_scope":"song",)", R"("feature_scope":"bar",)").feature_scope,
            FeatureScope::kDataset);
  // New models measure stage 2's offsets from the spline; a file without the field, the line.
  EXPECT_EQ(back.curve_offsets, CurveOffsetBase::kSpline);
  EXPECT_EQ(without(R"("curve_offsets":"spline",)", R"("curve_offsets":"curvy",)").curve_offsets,
            CurveOffsetBase::kLine);
  // The energy calibration: absent is off; present, it round-trips and is checked.
  EXPECT_FALSE(back.energy.enabled());
  EXPECT_EQ(to_json_text(m).find("energy"), std::string::npos);
  ModelConfig e = m;
  e.energy.log_scale = -0.6345;
  e.energy.exponent = 0.513;
  e.energy.local_exponent = 0.23;
  e.energy.pairs = 28;
  e.energy.split = "train";
  const ModelConfig eb = model_config_from_json_text(to_json_text(e), "t");
  EXPECT_TRUE(eb.energy.enabled());
  EXPECT_EQ(eb.energy.log_scale, -0.6345);
  EXPECT_EQ(eb.energy.exponent, 0.513);
  EXPECT_EQ(eb.energy.local_exponent, 0.23);
  EXPECT_EQ(eb.energy.pairs, 28);
  EXPECT_EQ(eb.energy.split, "train");
  EXPECT_EQ(to_json_text(eb), to_json_text(e));
  // Stage 2's offset gain: written only when it is not 1, absent is 1, and it round-trips.
  EXPECT_EQ(eb.energy.offset_gain, 1.0);
  EXPECT_EQ(to_json_text(e).find("offset_gain"), std::string::npos);
  ModelConfig og = e;
  og.energy.offset_gain = 1.57;
  og.energy.coarse_offset_gain = 3.11;
  EXPECT_NE(to_json_text(og).find(R"("offset_gain":1.57)"), std::string::npos) << to_json_text(og);
  EXPECT_NE(to_json_text(og).find(R"("coarse_offset_gain":3.11)"), std::string::npos) << to_json_text(og);
  EXPECT_EQ(model_config_from_json_text(to_json_text(og), "t").energy.offset_gain, 1.57);
  EXPECT_EQ(model_config_from_json_text(to_json_text(og), "t").energy.coarse_offset_gain, 3.11);
  EXPECT_EQ(eb.energy.coarse_offset_gain, 1.0);
  // The coarse beat pulse: the same (absent 0), and only on a coarse grid.
  EXPECT_EQ(eb.energy.coarse_pulse_depth, 0.0);
  EXPECT_EQ(to_json_text(e).find("coarse_pulse_depth"), std::string::npos);
  og.energy.coarse_pulse_depth = 0.232;
  EXPECT_NE(to_json_text(og).find(R"("coarse_pulse_depth":0.232)"), std::string::npos) << to_json_text(og);
  const ModelConfig pb = model_config_from_json_text(to_json_text(og), "t");
  EXPECT_EQ(pb.energy.coarse_pulse_depth, 0.232);
  EXPECT_EQ(pb.energy.pulse_depth_for(1), 0.0);
  EXPECT_EQ(pb.energy.pulse_depth_for(2), 0.232);
  for (auto breaks : {+[](EnergyCalibration& c) { c.exponent = -1; }, +[](EnergyCalibration& c) { c.max_gain = 0.5; },
                      +[](EnergyCalibration& c) { c.offset_gain = 0.1; }, +[](EnergyCalibration& c) { c.offset_gain = 5; },
                      +[](EnergyCalibration& c) { c.coarse_offset_gain = 4.5; },
                      +[](EnergyCalibration& c) { c.coarse_pulse_depth = 0.95; },
                      +[](EnergyCalibration& c) { c.coarse_pulse_depth = -0.1; },
                      +[](EnergyCalibration& c) { c.coarse_pulse_depth = std::nan(""); },
                      +[](EnergyCalibration& c) { c.coarse_pulse_depth = 0.2, c.pairs = 0; },
                      +[](EnergyCalibration& c) { c.log_scale = std::nan(""); }}) {
    ModelConfig x = e;
    breaks(x.energy);
    EXPECT_THROW(x.validate(), Error);
  }
  std::string zero = to_json_text(e);
  zero.replace(zero.find(R"("pairs":28)"), 10, R"("pairs":0)");
  EXPECT_THROW(model_config_from_json_text(zero, "t"), Error);
  // A misspelt or missing field is refused, not defaulted; local_exponent may be absent (1).
  std::string typo = to_json_text(e);
  typo.replace(typo.find(R"("exponent":)"), 11, R"("exponnent":)");
  EXPECT_THROW(model_config_from_json_text(typo, "t"), Error);
  std::string no_local = to_json_text(e);
  const std::string local_field = R"("local_exponent":0.23,)";
  ASSERT_NE(no_local.find(local_field), std::string::npos) << no_local;
  no_local.erase(no_local.find(local_field), local_field.size());
  EXPECT_EQ(model_config_from_json_text(no_local, "t").energy.local_exponent, 1.0);
  std::string no_scale = to_json_text(e);
  no_scale.erase(no_scale.find(R"("log_scale":)"), no_scale.find(',', no_scale.find(R"("log_scale":)")) + 1 - no_scale.find(R"("log_scale":)"));
  EXPECT_THROW(model_config_from_json_text(no_scale, "t"), Error);
  ModelConfig c2f = default_model_config("tiny");
  c2f.kind = ModelKind::kCurveToFrames;
  c2f.stage1 = default_net_config(Task::kCurveToFrames, "tiny");
  EXPECT_NO_THROW(c2f.validate());
  const std::string c2f_text = to_json_text(c2f);
  c2f.energy = e.energy;
  EXPECT_THROW(c2f.validate(), Error);
  // ... and in a file: the field does not belong to a one-network model.
  std::string c2f_energy = c2f_text;
  c2f_energy.insert(c2f_energy.size() - 1, R"(,"energy":{"log_scale":0,"exponent":1,"pairs":3})");
  EXPECT_NO_THROW(model_config_from_json_text(c2f_text, "t"));
  EXPECT_THROW(model_config_from_json_text(c2f_energy, "t"), Error);
  NetConfig c = default_net_config(Task::kKeyPoses);
  c.enc_heads = 3;
  EXPECT_THROW(c.validate(), Error);
  EXPECT_THROW(net_config_from_json_text(R"({"bogus": 1})", "t"), Error);
  EXPECT_THROW(net_config_from_json_text(R"({"attention": "nope"})", "t"), Error);
  EXPECT_THROW(default_net_config(Task::kKeyPoses, "huge"), Error);
  // The recipe's fields: decoder feedback and target statistics round-trip and are checked.
  ModelConfig r = default_model_config("tiny");
  r.stage1.feedback = false;
  r.targets1.mean.assign(kKeyPoseDim, 0.25f);
  r.targets1.std.assign(kKeyPoseDim, 0.5f);
  r.targets2.mean.assign(kCurveParamDim, 0.f);
  r.targets2.std.assign(kCurveParamDim, 1.f);
  const ModelConfig rb = model_config_from_json_text(to_json_text(r), "t");
  EXPECT_FALSE(rb.stage1.feedback);
  EXPECT_TRUE(rb.stage2.feedback);
  EXPECT_EQ(rb.targets1.mean, r.targets1.mean);
  EXPECT_EQ(rb.targets2.std, r.targets2.std);
  EXPECT_NO_THROW(rb.validate());
  r.targets1.std.pop_back();
  EXPECT_THROW(r.validate(), Error);
  EXPECT_THROW(net_config_from_json_text(R"({"feedback": 1})", "t"), Error);
}


TEST(runtime_test, generation_is_deterministic_causal_and_seed_dependent) {
  const Generator g(random_model_file(tiny_model(), false, 30));
  const auto beats = random_features(80, 1);
  const auto a = g.generate_key_poses(beats, 5), b = g.generate_key_poses(beats, 5), c = g.generate_key_poses(beats, 6);
  EXPECT_EQ(a.raw, b.raw);
  EXPECT_NE(a.raw, c.raw) << "another seed must give another dance";
  // Causal decoder, bounded look-ahead: changing beat 60's music leaves beats before
  // 60 - (n_enc + 1) * half window unchanged, and changes beat 60 itself.
  auto changed = beats;
  for (auto& x : changed[60]) x += 1.5f;
  const auto d = g.generate_key_poses(changed, 5);
  const int half = (tiny_model().stage1.window - 1) / 2;
  const int safe = 60 - (tiny_model().stage1.n_enc + 1) * half;
  ASSERT_GT(safe, 0);
  for (int i = 0; i < safe; ++i) EXPECT_EQ(d.raw[i], a.raw[i]) << "beat " << i;
  EXPECT_NE(d.raw[60], a.raw[60]);
  for (const auto& v : a.raw)
    for (float x : v) ASSERT_TRUE(std::isfinite(x));
}

TEST(runtime_test, every_variant_and_mask_runs_on_a_random_file) {
  for (Variant v : {Variant::kKpm, Variant::kLinear, Variant::kGnn})
    for (Attention a : {Attention::kLearned, Attention::kGlobal, Attention::kGaussian, Attention::kLocal}) {
      ModelConfig m = tiny_model();
      m.stage1 = tiny(Task::kKeyPoses, v, a);
      m.stage2 = tiny(Task::kCurves, v, a);
      const Generator g(random_model_file(m, false, 2));
      const auto keys = g.generate_key_poses(random_features(20, 3), 1);
      ASSERT_EQ(keys.poses.size(), 20u) << to_string(v) << "/" << to_string(a);
      EXPECT_EQ(g.generate_curve_params(random_features(19, 4), keys.poses, 1).size(), 19u);
    }
}

}  // namespace
}  // namespace df::model

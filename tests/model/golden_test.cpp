// Golden values of the Torch-free runtime, checked in every build (asan and no-torch included):
// a committed micro model (tests/model/data/micro.dfm, both stages, every tensor drawn at random
// so that no norm or bias is trivial) and what the generator gives on it for fixed inputs
// (tests/model/data/micro_expected.json). tests/nn checks the same expected values against the
// LibTorch networks, so they are the networks' values, not only the runtime's.
//
// Regenerate both after a deliberate change of the networks' arithmetic (the model is rebuilt
// from golden_model() below, the expected values computed by the runtime):
//   DANCEFORMER_REGENERATE_GOLDEN=1 build/bin/test_model --gtest_filter='golden_test.*'
// then run tests/nn (LibTorch builds) to confirm them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "base/file.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "golden_inputs.h"
#include "test_util.h"

namespace df::model {
namespace {

std::filesystem::path data_dir() { return test::source_dir() / "tests" / "model" / "data"; }

// The micro model: random_model_file, then every tensor (norms, running statistics, learned
// biases included) redrawn from a splitmix64 stream, variances positive.
ModelFile golden_model() {
  ModelConfig c = default_model_config("micro");
  c.stage1.dropout = c.stage2.dropout = 0;
  c.notes = "tests/model/golden_test.cpp golden_model()";
  test::SplitMix rng(20261217);
  auto stats = [&](int n, float spread) {
    FeatureStats s;
    for (int i = 0; i < n; ++i) {
      s.mean.push_back(rng.uniform(-spread, spread));
      s.std.push_back(rng.uniform(0.5f, 2.0f));
    }
    return s;
  };
  c.stats1 = stats(c.stage1.input_dim, 1.0f);
  c.stats2 = stats(c.stage2.input_dim, 1.0f);
  c.targets1 = stats(c.stage1.output_dim(), 0.3f);
  ModelFile m = random_model_file(c, false, 7);
  for (auto& t : m.tensors) {
    const bool var = t.name.find("running_var") != std::string::npos;
    for (auto& v : t.values) v = var ? rng.uniform(0.5f, 1.5f) : rng.uniform(-0.8f, 0.8f);
  }
  return m;
}

nlohmann::json expected_values(const Generator& g) {
  const auto beats = test::golden_step_features(test::kGoldenBeats, 5);
  const auto segments = test::golden_step_features(test::kGoldenBeats - 1, 6);
  const KeyPoseResult k = g.generate_key_poses(beats, test::kGoldenSeed);
  const auto curves = g.generate_curve_params(segments, k.poses, test::kGoldenSeed, false);
  nlohmann::json j;
  j["key_poses"] = nlohmann::json::array();
  for (const auto& v : k.raw) j["key_poses"].push_back(std::vector<float>(v.begin(), v.end()));
  j["curve_params"] = nlohmann::json::array();
  for (const auto& v : curves) j["curve_params"].push_back(std::vector<float>(v.begin(), v.end()));
  // A song longer than a chunk of 64 steps: the last step's key pose.
  const auto long_run = g.generate_key_poses(test::golden_step_features(test::kGoldenLongBeats, 8), test::kGoldenSeed);
  j["long_last_key_pose"] = std::vector<float>(long_run.raw.back().begin(), long_run.raw.back().end());
  return j;
}

void expect_close(const nlohmann::json& got, const nlohmann::json& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < want.size(); ++i) {
    if (want[i].is_array()) {
      expect_close(got[i], want[i], what + "[" + std::to_string(i) + "]");
      continue;
    }
    const double a = got[i].get<double>(), b = want[i].get<double>();
    // The runtime's float arithmetic is the same in every build; the margin only absorbs the
    // text round trip and a compiler's choice of contraction.
    ASSERT_NEAR(a, b, 1e-5 + 1e-5 * std::abs(b)) << what << "[" << i << "]";
  }
}

TEST(golden_test, micro_model_gives_the_committed_outputs) {
  const auto model_path = data_dir() / "micro.dfm";
  const auto expected_path = data_dir() / "micro_expected.json";
  if (std::getenv("DANCEFORMER_REGENERATE_GOLDEN")) {
    write_model_file(model_path, golden_model());
    write_file_atomic(expected_path, expected_values(Generator(model_path)).dump() + "\n");
    GTEST_SKIP() << "regenerated " << model_path << " and " << expected_path;
  }
  ASSERT_TRUE(std::filesystem::exists(model_path)) << model_path;
  // The committed file is the one golden_model() builds: its bytes are reproducible.
  EXPECT_EQ(model_file_to_bytes(golden_model()), model_file_to_bytes(read_model_file(model_path)));
  const Generator g(model_path);
  const auto want = nlohmann::json::parse(read_file_text(expected_path));
  const auto got = expected_values(g);
  ASSERT_EQ(want["key_poses"].size(), static_cast<size_t>(test::kGoldenBeats));
  ASSERT_EQ(want["curve_params"].size(), static_cast<size_t>(test::kGoldenBeats - 1));
  for (const char* key : {"key_poses", "curve_params", "long_last_key_pose"}) expect_close(got[key], want[key], key);
}

// The same values once more through a ModelFile in memory (no mapping), and a changed weight
// changes them: the comparison above is not vacuous.
TEST(golden_test, a_changed_weight_changes_the_outputs) {
  const ModelFile m = golden_model();
  const auto base = expected_values(Generator(m));
  ModelFile changed = m;
  for (auto& t : changed.tensors)
    if (t.name == "stage1.head.bias") t.values[0] += 0.01f;
  const auto other = expected_values(Generator(changed));
  EXPECT_NE(base["key_poses"], other["key_poses"]);
  const auto want = nlohmann::json::parse(read_file_text(data_dir() / "micro_expected.json"));
  expect_close(base["key_poses"], want["key_poses"], "in memory");
}

TEST(formats_test, curve_params_encode_and_decode_round_trip) {
  SegmentParams p;
  for (int c = 0; c < kNumCurves; ++c)
    p[static_cast<size_t>(c)] = {0.1 * (c % 7) - 0.3, -0.2, 0.05 * (c % 5), 0.25, 0.01 * c, 0.75, -0.02 * c};
  const CurveParamVector v = encode_curve_params(p);
  // The layout: curve 5's tension at 35, its d2 at 41.
  EXPECT_FLOAT_EQ(v[35], static_cast<float>(p[5].tension));
  EXPECT_FLOAT_EQ(v[41], static_cast<float>(p[5].d2));
  EXPECT_FLOAT_EQ(v[7 * 98 + 4], static_cast<float>(p[98].d1));
  const SegmentParams back = decode_curve_params(v);
  for (int c = 0; c < kNumCurves; ++c) {
    EXPECT_NEAR(back[static_cast<size_t>(c)].u1, 0.25, 1e-7);
    EXPECT_NEAR(back[static_cast<size_t>(c)].d1, p[static_cast<size_t>(c)].d1, 1e-6);
    EXPECT_NEAR(back[static_cast<size_t>(c)].bias, p[static_cast<size_t>(c)].bias, 1e-6);
  }
  EXPECT_NE(stage2_seed(1), 1u);
  EXPECT_EQ(stage2_seed(stage2_seed(9)), 9u);
}

}  // namespace
}  // namespace df::model

// The curves written to a .glb file hold the curves exactly: the file is parsed here from its
// bytes (GLB chunks, accessors, buffer views; nothing from src/io), its CUBICSPLINE samplers are
// evaluated by the glTF 2.0 specification's Hermite formula (Appendix C), and the result must
// equal our curve evaluation within 1e-5 at 1000 random times. glTF requires unit rotation key
// values, so that holds where the curves' rotation values at the keys are unit (fitted curves of
// smooth motion); where they are not (random parameters) the writer scales each key's
// (in, value, out) by 1 / |value|, and the file equals our (normalised) rotation at the keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "curve_fixtures.h"
#include "curves/fit.h"
#include "curves/tcb.h"
#include "io/motion_io.h"
#include "test_util.h"

using namespace df::curves;
using nlohmann::json;

namespace {

// One glTF sampler read from the file: key times and, per key, (in-tangent, value, out-tangent).
struct Sampler {
  std::string interpolation;
  int width = 0;                     // 3 (translation) or 4 (rotation)
  std::vector<float> times;          // input accessor
  std::vector<float> out;            // output accessor, 3 * keys * width floats for CUBICSPLINE
};

struct GlbFile {
  json doc;
  std::string bin;
};

uint32_t u32(const std::string& s, size_t at) {
  uint32_t v;
  std::memcpy(&v, s.data() + at, 4);  // GLB is little-endian, as is this machine (x86-64)
  return v;
}

GlbFile parse_glb(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string b = ss.str();
  GlbFile g;
  if (b.size() < 20 || u32(b, 0) != 0x46546C67u || u32(b, 4) != 2u || u32(b, 8) != b.size()) {
    ADD_FAILURE() << "not a GLB 2 file";
    return g;
  }
  const uint32_t json_len = u32(b, 12);
  EXPECT_EQ(u32(b, 16), 0x4E4F534Au);  // "JSON"
  g.doc = json::parse(b.substr(20, json_len));
  const size_t bin_at = 20 + json_len;
  if (bin_at + 8 <= b.size()) {
    EXPECT_EQ(u32(b, bin_at + 4), 0x004E4942u);  // "BIN\0"
    g.bin = b.substr(bin_at + 8, u32(b, bin_at));
  }
  return g;
}

std::vector<float> read_float_accessor(const GlbFile& g, int index, int components) {
  const json& acc = g.doc["accessors"][index];
  EXPECT_EQ(acc["componentType"].get<int>(), 5126);  // float
  const json& view = g.doc["bufferViews"][acc["bufferView"].get<int>()];
  const size_t offset = view.value("byteOffset", 0) + acc.value("byteOffset", 0);
  const size_t count = acc["count"].get<size_t>() * components;
  EXPECT_FALSE(view.contains("byteStride"));
  EXPECT_LE(offset + 4 * count, g.bin.size());
  std::vector<float> v(count);
  std::memcpy(v.data(), g.bin.data() + offset, 4 * count);
  return v;
}

// glTF 2.0 Appendix C: v = (2t^3 - 3t^2 + 1) v_k + t_d (t^3 - 2t^2 + t) b_k + (-2t^3 + 3t^2) v_k+1
// + t_d (t^3 - t^2) a_k+1, with t_d = t_k+1 - t_k and t = (t_c - t_k) / t_d; clamped outside.
std::vector<double> evaluate(const Sampler& s, double tc) {
  const int n = static_cast<int>(s.times.size()), w = s.width;
  auto a = [&](int k, int c) { return static_cast<double>(s.out[(3 * k + 0) * w + c]); };
  auto v = [&](int k, int c) { return static_cast<double>(s.out[(3 * k + 1) * w + c]); };
  auto b = [&](int k, int c) { return static_cast<double>(s.out[(3 * k + 2) * w + c]); };
  std::vector<double> r(w);
  if (tc <= s.times.front() || tc >= s.times.back()) {
    const int k = tc <= s.times.front() ? 0 : n - 1;
    for (int c = 0; c < w; ++c) r[c] = v(k, c);
    return r;
  }
  int k = 0;
  while (k + 2 < n && tc >= s.times[k + 1]) ++k;
  const double td = static_cast<double>(s.times[k + 1]) - s.times[k];
  const double t = (tc - s.times[k]) / td, t2 = t * t, t3 = t2 * t;
  for (int c = 0; c < w; ++c) {
    r[c] = (2 * t3 - 3 * t2 + 1) * v(k, c) + td * (t3 - 2 * t2 + t) * b(k, c) +
           (-2 * t3 + 3 * t2) * v(k + 1, c) + td * (t3 - t2) * a(k + 1, c);
  }
  return r;
}

// node name -> path ("translation" / "rotation") -> sampler, from the file's first animation.
std::map<std::string, std::map<std::string, Sampler>> read_samplers(const GlbFile& g) {
  std::map<std::string, std::map<std::string, Sampler>> out;
  const json& anim = g.doc["animations"][0];
  for (const json& ch : anim["channels"]) {
    const std::string node = g.doc["nodes"][ch["target"]["node"].get<int>()]["name"];
    const std::string path = ch["target"]["path"];
    const json& js = anim["samplers"][ch["sampler"].get<int>()];
    Sampler s;
    s.interpolation = js["interpolation"];
    s.width = path == "rotation" ? 4 : 3;
    s.times = read_float_accessor(g, js["input"].get<int>(), 1);
    s.out = read_float_accessor(g, js["output"].get<int>(), s.width);
    out[node][path] = std::move(s);
  }
  return out;
}

void expect_file_holds_curves(const Curves& curves, const std::filesystem::path& path,
                              unsigned seed, bool exact_between_keys) {
  df::io::write_gltf(path, curves.to_keyframes());
  const GlbFile g = parse_glb(path);
  ASSERT_TRUE(g.doc.contains("animations"));
  const auto samplers = read_samplers(g);
  const auto& names = df::motion::smpl_skeleton().names;
  const std::string root = std::string(names[0]);
  ASSERT_TRUE(samplers.count(root) && samplers.at(root).count("translation"));
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    const std::string name(names[j]);
    ASSERT_TRUE(samplers.count(name) && samplers.at(name).count("rotation")) << name;
    const Sampler& s = samplers.at(name).at("rotation");
    EXPECT_EQ(s.interpolation, "CUBICSPLINE") << name;
    ASSERT_EQ(s.out.size(), 3 * s.times.size() * 4) << name;
  }
  const Sampler& tr = samplers.at(root).at("translation");
  EXPECT_EQ(tr.interpolation, "CUBICSPLINE");
  ASSERT_EQ(tr.out.size(), 3 * tr.times.size() * 3);
  // glTF: a_1 and b_n should be zero.
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(tr.out[c], 0.0f);
    EXPECT_EQ(tr.out[tr.out.size() - 3 + c], 0.0f);
  }

  // Every rotation key value in the file is a unit quaternion.
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    const Sampler& s = samplers.at(std::string(names[j])).at("rotation");
    for (size_t k = 0; k < s.times.size(); ++k) {
      const float* v = &s.out[(3 * k + 1) * 4];
      EXPECT_NEAR(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]), 1.0, 1e-6);
    }
  }
  // Times: 1000 random ones (exact curves), or every key time of every rotation track.
  std::vector<double> times;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(curves.start_s(), curves.end_s());
  if (exact_between_keys) {
    // Times a float can hold, as a player's clock in a single-precision file would be.
    for (int i = 0; i < 1000; ++i) times.push_back(static_cast<float>(U(rng)));
  } else {
    for (const auto& [name, paths] : samplers)
      for (const auto& [p, s] : paths) times.insert(times.end(), s.times.begin(), s.times.end());
  }
  ASSERT_GE(times.size(), 1000u);
  double worst_root = 0, worst_rot = 0;
  for (const double t : times) {
    const df::motion::Pose ours = curves.pose_at(t);
    const auto r = evaluate(tr, t);
    worst_root = std::max({worst_root, std::abs(r[0] - ours.root_translation_m.x),
                           std::abs(r[1] - ours.root_translation_m.y),
                           std::abs(r[2] - ours.root_translation_m.z)});
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      const Sampler& rot = samplers.at(std::string(names[j])).at("rotation");
      if (!exact_between_keys &&
          !std::binary_search(rot.times.begin(), rot.times.end(), static_cast<float>(t))) {
        continue;  // not one of this track's keys
      }
      auto q = evaluate(rot, t);
      const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      for (auto& x : q) x /= n;  // glTF: the rotation result must be normalised
      const auto& o = ours.local_rotations[j];
      // q and -q are the same rotation; our curves keep the canonical sign of the file's keys.
      const double s = q[0] * o.x + q[1] * o.y + q[2] * o.z + q[3] * o.w < 0 ? -1.0 : 1.0;
      worst_rot = std::max({worst_rot, std::abs(s * q[0] - o.x), std::abs(s * q[1] - o.y),
                            std::abs(s * q[2] - o.z), std::abs(s * q[3] - o.w)});
    }
  }
  EXPECT_LT(worst_root, 1e-5);
  EXPECT_LT(worst_rot, 1e-5);
  ::testing::Test::RecordProperty("worst_root_m", std::to_string(worst_root));
  ::testing::Test::RecordProperty("worst_rotation_component", std::to_string(worst_rot));
}

}  // namespace

TEST(gltf_export_test, random_curves_in_a_glb_file_equal_our_evaluation_at_every_key) {
  std::mt19937 rng(2024);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 16;
  const Curves curves(df::test::random_curves(rng, spec));
  df::test::TempDir dir;
  expect_file_holds_curves(curves, dir / "random.glb", 5, false);
}

TEST(gltf_export_test, fitted_curves_in_a_glb_file_equal_our_evaluation_by_the_gltf_formula) {
  // Fitted curves of a smooth motion (rotation keys then lie near, not on, the unit sphere).
  df::motion::MotionClip clip;
  clip.fps = 30;
  for (int f = 0; f <= 240; ++f) {
    const double t = f / 30.0;
    df::motion::Pose p;
    p.root_translation_m = {0.4 * std::sin(0.9 * t), 0.9 + 0.04 * std::sin(5.0 * t), 0.2 * t};
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      p.local_rotations[j] = df::motion::from_axis_angle(df::motion::Vec3{
          0.5 * std::sin(2.3 * t + j), 0.4 * std::sin(1.7 * t + 0.3 * j), 0.3 * std::cos(t)});
    }
    clip.frames.push_back(p);
  }
  std::vector<double> beats;
  for (double b = 0.35; b < 7.9; b += 0.47) beats.push_back(b);
  FitOptions opt;
  opt.max_iterations = 10;
  const Curves curves(fit_curves(clip, beats, opt));
  df::test::TempDir dir;
  expect_file_holds_curves(curves, dir / "fitted.glb", 6, true);
}

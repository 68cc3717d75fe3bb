// The glTF writer: structure (nodes, skin, mesh, animation) and CUBICSPLINE tracks.
#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"
#include "motion/keyframes.h"

using namespace df;
using namespace df::motion;
using df::test::TempDir;

namespace {

// The JSON chunk of a .glb.
nlohmann::json glb_json(const std::filesystem::path& path) {
  const auto b = read_file_bytes(path);
  EXPECT_GE(b.size(), 20u);
  std::uint32_t magic, version, total, js_len, js_type;
  std::memcpy(&magic, b.data(), 4);
  std::memcpy(&version, b.data() + 4, 4);
  std::memcpy(&total, b.data() + 8, 4);
  std::memcpy(&js_len, b.data() + 12, 4);
  std::memcpy(&js_type, b.data() + 16, 4);
  EXPECT_EQ(magic, 0x46546C67u);
  EXPECT_EQ(version, 2u);
  EXPECT_EQ(total, b.size());
  EXPECT_EQ(js_type, 0x4E4F534Au);
  EXPECT_EQ(js_len % 4, 0u);
  return nlohmann::json::parse(std::string(b.begin() + 20, b.begin() + 20 + js_len));
}

// A cubic polynomial and its derivative (the exact Hermite data for its keys).
Vec3 poly(double t) { return {0.1 + 0.5 * t - 0.3 * t * t + 0.2 * t * t * t, 0.9 + 0.1 * t * t, -0.2 * t}; }
Vec3 dpoly(double t) { return {0.5 - 0.6 * t + 0.6 * t * t, 0.2 * t, -0.2}; }

}  // namespace

TEST(gltf_test, glb_has_named_joint_nodes_skin_mesh_and_linear_animation) {
  TempDir dir;
  const auto clip = test::random_clip(10, 30, 1);
  io::write_motion(dir / "m.glb", clip);
  const auto doc = glb_json(dir / "m.glb");
  const auto& sk = smpl_skeleton();
  EXPECT_EQ(doc["asset"]["version"], "2.0");
  ASSERT_EQ(doc["nodes"].size(), 26u);  // Armature + 24 joints + Body
  EXPECT_EQ(doc["nodes"][0]["name"], "Armature");
  for (int j = 0; j < kNumJoints; ++j) {
    const auto& n = doc["nodes"][1 + j];
    EXPECT_EQ(n["name"], std::string(sk.names[j]));
    if (j > 0) {
      EXPECT_NEAR(n["translation"][0].get<double>(), sk.rest_offsets_m[j].x, 1e-7);
      EXPECT_NEAR(n["translation"][1].get<double>(), sk.rest_offsets_m[j].y, 1e-7);
      // The parent lists this joint as a child.
      const auto& kids = doc["nodes"][1 + sk.parents[j]]["children"];
      EXPECT_NE(std::find(kids.begin(), kids.end(), 1 + j), kids.end()) << sk.names[j];
    }
  }
  EXPECT_EQ(doc["skins"][0]["joints"].size(), 24u);
  const int ibm = doc["skins"][0]["inverseBindMatrices"];
  EXPECT_EQ(doc["accessors"][ibm]["type"], "MAT4");
  EXPECT_EQ(doc["nodes"][25]["mesh"], 0);
  EXPECT_EQ(doc["nodes"][25]["skin"], 0);
  const auto& anim = doc["animations"][0];
  EXPECT_EQ(anim["channels"].size(), 25u);  // pelvis translation + 24 rotations
  for (const auto& s : anim["samplers"]) {
    EXPECT_EQ(s["interpolation"], "LINEAR");
    EXPECT_EQ(s["input"], anim["samplers"][0]["input"]);  // one shared time accessor
  }
  const auto& times = doc["accessors"][anim["samplers"][0]["input"].get<int>()];
  EXPECT_EQ(times["count"], 10);
  EXPECT_NEAR(times["max"][0].get<double>(), 9.0 / 30, 1e-7);
}

TEST(gltf_test, cubicspline_tracks_store_three_outputs_per_key_and_read_back_exactly) {
  // Keys at uneven times on a cubic polynomial with exact tangents: the Hermite curve glTF
  // defines (tangents in units per second, x key interval) is that polynomial.
  const std::vector<double> times = {0.0, 0.3, 0.7, 1.2, 2.0};
  Keyframes k;
  k.root_translation_m.interpolation = Interpolation::kCubicSpline;
  k.root_translation_m.times_s = times;
  for (double t : times) {
    k.root_translation_m.values.insert(k.root_translation_m.values.end(), {dpoly(t), poly(t), dpoly(t)});
  }
  // Rotations: a constant-speed turn about y, q(t) = (0, sin(wt/2), 0, cos(wt/2)), with
  // tangent dq/dt = (0, w/2 cos, 0, -w/2 sin); the normalised Hermite stays close to it.
  const double w = 1.3;
  for (int j = 0; j < kNumJoints; ++j) {
    auto& r = k.rotations[j];
    r.interpolation = Interpolation::kCubicSpline;
    r.times_s = times;
    for (double t : times) {
      const Quat q{0, std::sin(w * t / 2), 0, std::cos(w * t / 2)};
      const Quat d{0, w / 2 * std::cos(w * t / 2), 0, -w / 2 * std::sin(w * t / 2)};
      r.values.insert(r.values.end(), {d, q, d});
    }
  }
  TempDir dir;
  io::write_gltf(dir / "c.glb", k);
  const auto doc = glb_json(dir / "c.glb");
  for (const auto& s : doc["animations"][0]["samplers"]) {
    EXPECT_EQ(s["interpolation"], "CUBICSPLINE");
    EXPECT_EQ(doc["accessors"][s["output"].get<int>()]["count"].get<int>(), 3 * 5);
  }
  // The stored tangents are the per-second derivatives themselves (glTF multiplies them by the
  // key interval); a_1 and b_n are zero.
  {
    const auto bytes = read_file_bytes(dir / "c.glb");
    std::uint32_t js_len;
    std::memcpy(&js_len, bytes.data() + 12, 4);
    const size_t bin_start = 20 + js_len + 8;
    const auto& ch = doc["animations"][0]["channels"][0];
    ASSERT_EQ(ch["target"]["path"], "translation");
    const int out = doc["animations"][0]["samplers"][ch["sampler"].get<int>()]["output"];
    const auto& acc = doc["accessors"][out];
    const auto& view = doc["bufferViews"][acc["bufferView"].get<int>()];
    const size_t off = bin_start + view["byteOffset"].get<size_t>() + acc.value("byteOffset", size_t{0});
    auto stored = [&](int element, int comp) {
      float f;
      std::memcpy(&f, bytes.data() + off + (3 * element + comp) * 4, 4);
      return static_cast<double>(f);
    };
    for (size_t key = 0; key < times.size(); ++key) {
      const Vec3 d = dpoly(times[key]), v = poly(times[key]);
      EXPECT_NEAR(stored(3 * key + 1, 0), v.x, 1e-6);
      EXPECT_NEAR(stored(3 * key, 0), key == 0 ? 0.0 : d.x, 1e-6) << key;
      EXPECT_NEAR(stored(3 * key + 2, 0), key + 1 == times.size() ? 0.0 : d.x, 1e-6) << key;
    }
  }
  const auto back = io::read_motion(dir / "c.glb");
  EXPECT_DOUBLE_EQ(back.fps, 60.0);  // uneven keys: sampled at 60 fps, generate's default
  ASSERT_EQ(back.num_frames(), 121);
  for (int f = 0; f < back.num_frames(); ++f) {
    const double t = f / 60.0;
    EXPECT_TRUE(test::near(back.frames[f].root_translation_m, poly(t), 1e-6)) << t;
    const Quat want{0, std::sin(w * t / 2), 0, std::cos(w * t / 2)};
    EXPECT_TRUE(test::same_rotation(back.frames[f].local_rotations[5], want, 2e-3)) << t;
  }
}

TEST(gltf_test, gltf_writes_a_bin_beside_it) {
  TempDir dir;
  io::write_motion(dir / "m.gltf", test::random_clip(5, 30, 2));
  const auto files = dir.files();
  EXPECT_EQ(files.size(), 2u);
  const auto doc = nlohmann::json::parse(read_file_text(dir / "m.gltf"));
  EXPECT_EQ(doc["buffers"][0]["uri"], "m.bin");
  EXPECT_TRUE(std::filesystem::exists(dir / "m.bin"));
}

TEST(gltf_test, reader_rejects_non_smpl_and_broken_files) {
  TempDir dir;
  test::write_text(dir / "empty.glb", "");
  EXPECT_THROW(io::read_motion(dir / "empty.glb"), df::Error);
  test::write_text(dir / "junk.glb", "glTF\x02\0\0\0garbage");
  try {
    io::read_motion(dir / "junk.glb");
    FAIL();
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.glb"), std::string::npos) << e.what();
  }
  test::write_text(dir / "plain.gltf", R"({"asset":{"version":"2.0"},"nodes":[{"name":"Cube"}]})");
  try {
    io::read_motion(dir / "plain.gltf");
    FAIL();
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("no node named Pelvis"), std::string::npos) << e.what();
  }
}

// Float32 key times: a 3-minute 60 fps .glb reads back at 60 fps with every frame (the last key
// time and the grid of a long clip are off by a few float32 units in the last place).
TEST(gltf_test, long_60fps_glb_reads_back_at_its_rate_with_every_frame) {
  TempDir dir;
  for (const int frames : {480, 3 * 60 * 60 + 1}) {
    MotionClip clip;
    clip.fps = 60;
    clip.frames.resize(frames);
    for (int t = 0; t < frames; ++t) clip.frames[t].root_translation_m = {0.001 * t, 0.9, 0};
    io::write_motion(dir / "long.glb", clip);
    const auto back = io::read_motion(dir / "long.glb");
    EXPECT_EQ(back.fps, 60) << frames;
    EXPECT_EQ(back.num_frames(), frames);
  }
}

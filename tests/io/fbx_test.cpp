// The FBX 7.4 binary writer (io/formats.h write_fbx): the record structure as the format's
// public descriptions give it (src/io/fbx_writer.cpp), the Euler unwrapping, the speed.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "motion/euler.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace {

using df::motion::kNumJoints;
using df::motion::MotionClip;
using df::motion::Quat;
using df::motion::Vec3;

MotionClip test_clip(double fps, int frames) {
  MotionClip c;
  c.fps = fps;
  c.frames.resize(frames);
  for (int t = 0; t < frames; ++t) {
    auto& f = c.frames[t];
    f.root_translation_m = {0.3 * std::sin(0.01 * t), 0.9, 0.002 * t};
    for (int j = 0; j < kNumJoints; ++j) {
      // The pelvis spins about y (3 degrees a frame, many turns); the others swing.
      f.local_rotations[j] = j == 0 ? df::motion::from_axis_angle({0, 1, 0}, 0.05236 * t)
                                    : df::motion::from_axis_angle(Vec3{0.3, 0.5, 0.2} * std::sin(0.05 * t + j));
    }
  }
  return c;
}

std::uint32_t u32(const std::string& b, size_t at) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

// Walks one list of records from `at` to its null record; checks each record's end offset
// against its content; returns the names. Throws on an inconsistency.
struct Walk {
  const std::string& b;
  std::map<std::string, int> counts;
  size_t list(size_t at, size_t limit, std::vector<std::string>* names) {
    while (true) {
      if (at + 13 > limit) throw std::runtime_error("list runs past its end");
      const std::uint32_t end = u32(b, at), nprops = u32(b, at + 4), plen = u32(b, at + 8);
      if (end == 0) return at + 13;  // the null record (13 zero bytes)
      const std::string name = b.substr(at + 13, static_cast<unsigned char>(b[at + 12]));
      if (names) names->push_back(name);
      ++counts[name];
      size_t p = at + 13 + name.size() + plen;
      if (end > limit || p > end) throw std::runtime_error("bad end offset of " + name);
      if (p < end) p = list(p, end, nullptr);
      if (p != end) throw std::runtime_error("record " + name + " does not end at its offset");
      (void)nprops;
      at = end;
    }
  }
};

TEST(Fbx, RecordStructureHeaderAndFooter) {
  const auto clip = test_clip(60, 130);
  const std::string b = df::io::fbx_bytes(clip);
  ASSERT_GT(b.size(), 27u + 160u);
  EXPECT_EQ(b.substr(0, 23), std::string("Kaydara FBX Binary  \x00\x1a\x00", 23));
  EXPECT_EQ(u32(b, 23), 7400u);
  Walk w{b, {}};
  std::vector<std::string> top;
  size_t end = 0;
  ASSERT_NO_THROW(end = w.list(27, b.size(), &top));
  EXPECT_EQ(top, (std::vector<std::string>{"FBXHeaderExtension", "FileId", "CreationTime", "Creator",
                                           "GlobalSettings", "Documents", "References", "Definitions", "Objects",
                                           "Connections", "Takes"}));
  EXPECT_EQ(w.counts["Model"], kNumJoints + 2);  // the Null, the joints, the mesh
  EXPECT_EQ(w.counts["Geometry"], 1);
  EXPECT_EQ(w.counts["Deformer"], 1 + kNumJoints);  // the Skin, a Cluster per joint
  EXPECT_EQ(w.counts["PoseNode"], 1 + kNumJoints);
  EXPECT_EQ(w.counts["NodeAttribute"], kNumJoints);
  EXPECT_EQ(w.counts["AnimationCurveNode"], kNumJoints + 1);
  EXPECT_EQ(w.counts["AnimationCurve"], 3 * (kNumJoints + 1));
  EXPECT_EQ(w.counts["KeyTime"], 3 * (kNumJoints + 1));
  // Connections: per joint model + attribute, per curve node layer + model, per curve its node.
  // The mesh: geometry to model, model to the scene, skin to geometry, per cluster skin + joint.
  const int skeleton_and_animation = 1 + 2 * kNumJoints + 1 + 2 * (kNumJoints + 1) + 3 * (kNumJoints + 1);
  EXPECT_EQ(w.counts["C"], skeleton_and_animation + 3 + 2 * kNumJoints);
  // Footer: id, 4 zeros, padding to 16, version, 120 zeros, magic.
  const size_t pad_at = end + 16 + 4;
  const size_t version_at = b.size() - 16 - 120 - 4;
  EXPECT_EQ(version_at % 16, 0u);
  EXPECT_GE(version_at - pad_at, 1u);
  EXPECT_LE(version_at - pad_at, 16u);
  EXPECT_EQ(u32(b, version_at), 7400u);
  EXPECT_EQ(static_cast<unsigned char>(b[end]), 0xfa);
  // Reproducible: the same motion gives the same bytes.
  EXPECT_EQ(df::io::fbx_bytes(clip), b);

  // Without the mesh: the skeleton and the animation only.
  df::io::FbxOptions no_mesh;
  no_mesh.mesh = false;
  const std::string s = df::io::fbx_bytes(clip, no_mesh);
  Walk w2{s, {}};
  ASSERT_NO_THROW(w2.list(27, s.size(), nullptr));
  EXPECT_EQ(w2.counts["Model"], kNumJoints + 1);
  EXPECT_EQ(w2.counts["Geometry"], 0);
  EXPECT_EQ(w2.counts["C"], skeleton_and_animation);
}

TEST(Fbx, EulerKeysAreUnwrappedAndExact) {
  const auto clip = test_clip(60, 400);  // the pelvis turns 400 x 3 degrees = 3.3 turns
  const df::motion::EulerOrder zyx = {2, 1, 0};
  double worst_step = 0, worst_rot = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    const auto e = df::io::fbx_euler_degrees(clip, j);
    ASSERT_EQ(e.size(), clip.frames.size());
    for (size_t t = 0; t < e.size(); ++t) {
      if (t > 0)
        for (int c = 0; c < 3; ++c) worst_step = std::max(worst_step, std::abs(e[t][c] - e[t - 1][c]));
      const double k = M_PI / 180;
      const Quat q = df::motion::from_euler({e[t][2] * k, e[t][1] * k, e[t][0] * k}, zyx);
      worst_rot = std::max(worst_rot, df::motion::angle_between(q, clip.frames[t].local_rotations[j]));
    }
  }
  std::printf("fbx euler: largest key-to-key step %.3f deg, largest rotation error %.3g rad\n", worst_step, worst_rot);
  EXPECT_LE(worst_step, 180.0);
  EXPECT_LT(worst_step, 10.0);  // this motion moves at most ~3 degrees a frame
  EXPECT_LT(worst_rot, 1e-6);  // angle_between resolves about 3e-8 rad near 0
  // The spinning pelvis's yaw keeps growing past 360 degrees instead of wrapping.
  const auto pelvis = df::io::fbx_euler_degrees(clip, 0);
  EXPECT_GT(std::abs(pelvis.back()[1]) + std::abs(pelvis.back()[0]) + std::abs(pelvis.back()[2]), 360.0);
}

TEST(Fbx, TimeModeAndWriteErrors) {
  df::test::TempDir d;
  const auto clip = test_clip(30, 10);
  df::io::write_fbx(d / "a.fbx", clip);
  EXPECT_EQ(df::read_file_bytes(d / "a.fbx").size(), df::io::fbx_bytes(clip).size());
  try {
    df::io::write_fbx(d / "missing" / "b.fbx", clip);
    FAIL() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kOutput);
    EXPECT_NE(std::string(e.what()).find("b.fbx"), std::string::npos) << e.what();
  }
  EXPECT_EQ(d.files(), std::vector<std::string>{"a.fbx"});
}

// Speed: a 3-minute dance at 60 fps (10 801 frames). Target: under 0.2 s (docs/PERFORMANCE.md).
TEST(Fbx, ThreeMinutesAt60FpsIsFast) {
  const auto clip = test_clip(60, 3 * 60 * 60 + 1);
  df::test::TempDir d;
  double best = 1e9;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    df::io::write_fbx(d / "long.fbx", clip);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  const auto bytes = df::read_file_bytes(d / "long.fbx").size();
  std::printf("fbx: 3 min at 60 fps (%d frames) written in %.3f s (best of 3), %zu bytes\n", clip.num_frames(), best,
              bytes);
  EXPECT_LT(best, 1.0);  // loose here (a shared, possibly debug build); the figure is in docs/PERFORMANCE.md
}

}  // namespace

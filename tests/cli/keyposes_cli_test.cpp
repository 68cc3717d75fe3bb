// generate --keyposes ("Editing"), run as a user runs it on the example song with the
// shipped model: the curves JSON carries each segment's key fingerprint (segment_keys), so an
// unedited file gives its own dance back (byte for byte), an edited key pose changes only the
// segments beside it, and key poses made for a longer song are refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "curves/tcb.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "model/model_file.h"
#include "motion/clip.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace fs = std::filesystem;
using df::test::run_cli;
using df::test::TempDir;

namespace {

std::vector<std::string> gen(std::vector<std::string> extra) {
  std::vector<std::string> a = {"generate",
                                (df::test::source_dir() / "samples" / "sectoid_metal_madness_excerpt.ogg").string(),
                                "--model", (df::test::source_dir() / "models" / "danceformer-default.dfm").string()};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

// The largest joint distance (m) between two poses.
double pose_distance(const df::motion::Pose& a, const df::motion::Pose& b) {
  const auto& sk = df::motion::smpl_skeleton();
  const auto pa = df::motion::forward_kinematics(sk, a).positions_m, pb = df::motion::forward_kinematics(sk, b).positions_m;
  double m = 0;
  for (int j = 0; j < df::motion::kNumJoints; ++j) m = std::max(m, df::motion::norm(pa[j] - pb[j]));
  return m;
}

bool same_segment(const std::array<df::curves::TcbParams, df::curves::kNumCurves>& a,
                  const std::array<df::curves::TcbParams, df::curves::kNumCurves>& b) {
  for (int c = 0; c < df::curves::kNumCurves; ++c) {
    const auto &p = a[static_cast<size_t>(c)], &q = b[static_cast<size_t>(c)];
    if (p.tension != q.tension || p.continuity != q.continuity || p.bias != q.bias || p.u1 != q.u1 || p.d1 != q.d1 ||
        p.u2 != q.u2 || p.d2 != q.d2)
      return false;
  }
  return true;
}

}  // namespace

TEST(KeyposesCli, AnUneditedFileGivesItsOwnDance) {
  TempDir d;
  auto r = run_cli(gen({"--seed", "2", "-o", (d / "a.json").string(), "--also", (d / "a.glb").string(), "--also",
                        (d / "a.bvh").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto raw = df::io::read_curves_json(d / "a.json");
  ASSERT_EQ(raw.segment_keys.size(), raw.segments.size());
  // The example is keyed on every 2nd beat: the file carries the shipped model's beat pulse, and
  // the dance made from the file plays on it (the same bytes below).
  EXPECT_NE(r.err.find("a key on every 2nd"), std::string::npos) << r.err;
  const double depth =
      df::model::read_model_file(df::test::source_dir() / "models" / "danceformer-default.dfm").config.energy.coarse_pulse_depth;
  EXPECT_GT(depth, 0);
  EXPECT_EQ(raw.pulse.depth, depth);
  EXPECT_GE(raw.pulse.beat_times_s.size(), 2u * (raw.beat_times_s.size() - 3));  // two beats per key, less the cover keys
  r = run_cli(gen({"--keyposes", (d / "a.json").string(), "-o", (d / "b.glb").string(), "--also",
                   (d / "b.bvh").string(), "--also", (d / "b.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(std::to_string(raw.num_segments()) + " of " + std::to_string(raw.num_segments()) +
                       " segments' curves kept"),
            std::string::npos)
      << r.err;
  // Exact: the same bytes (the cleaned .glb and .bvh, and the curves).
  EXPECT_EQ(df::test::read_text(d / "a.glb"), df::test::read_text(d / "b.glb"));
  EXPECT_EQ(df::test::read_text(d / "a.bvh"), df::test::read_text(d / "b.bvh"));
  EXPECT_EQ(df::test::read_text(d / "a.json"), df::test::read_text(d / "b.json"));
  // Also uncleaned: the exact curves.
  r = run_cli(gen({"--seed", "2", "--no-cleanup", "-o", (d / "nc.glb").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_cli(gen({"--keyposes", (d / "a.json").string(), "--no-cleanup", "-o", (d / "nc2.glb").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(df::test::read_text(d / "nc.glb"), df::test::read_text(d / "nc2.glb"));
}

TEST(KeyposesCli, AnEditChangesOnlyTheSegmentsBesideIt) {
  TempDir d;
  auto r = run_cli(gen({"--seed", "11", "-o", (d / "orig.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  df::curves::RawCurves raw = df::io::read_curves_json(d / "orig.json");
  const int n = raw.num_keys(), k = n / 2;
  ASSERT_GT(n, 10);
  // A user raises the left arm and steps 10 cm aside at key k, in any tool (here: the JSON).
  const auto& sk = df::motion::smpl_skeleton();
  df::motion::Pose& p = raw.key_poses[k];
  p.local_rotations[*sk.find("L_Shoulder")] = df::motion::from_axis_angle(df::motion::Vec3{0, 0, 1}, 1.2);
  p.root_translation_m.x += 0.1;
  df::io::write_curves_json(d / "edited.json", raw);
  r = run_cli(gen({"--keyposes", (d / "edited.json").string(), "--no-cleanup", "-o", (d / "new.json").string(),
                   "--also", (d / "new.bvh").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(std::to_string(n - 3) + " of " + std::to_string(n - 1) + " segments' curves kept"),
            std::string::npos)
      << r.err;
  const df::curves::RawCurves back = df::io::read_curves_json(d / "new.json");
  const df::curves::RawCurves orig = df::io::read_curves_json(d / "orig.json");
  ASSERT_EQ(back.beat_times_s, orig.beat_times_s);
  // The parameters: every segment but the two that meet at key k is the stored one.
  for (int s = 0; s < back.num_segments(); ++s)
    EXPECT_EQ(same_segment(back.segments[s], orig.segments[s]), s != k - 1 && s != k) << "segment " << s;
  // The motion: the same outside the segments k-2 .. k+1 (the tangents at keys k-1 and k+1 see
  // the neighbouring segment's first / last inner knot), the edited pose at its beat.
  const df::curves::Curves a(orig), b(back);
  const double lo = orig.beat_times_s[k - 2], hi = orig.beat_times_s[k + 2];
  double outside = 0, inside = 0;
  for (int f = 0; f <= static_cast<int>(orig.beat_times_s.back() * 240); ++f) {
    const double t = f / 240.0, dist = pose_distance(a.pose_at(t), b.pose_at(t));
    (t < lo || t > hi ? outside : inside) = std::max(t < lo || t > hi ? outside : inside, dist);
  }
  EXPECT_EQ(outside, 0.0);
  EXPECT_GT(inside, 0.05);
  EXPECT_LT(pose_distance(b.pose_at(orig.beat_times_s[k]), raw.key_poses[k]), 1e-6);
  // The written uncleaned motion agrees (the .bvh frames, at 60 fps).
  const df::motion::MotionClip bvh = df::io::read_motion(d / "new.bvh");
  for (int f = 0; f < bvh.num_frames(); f += 7) EXPECT_LT(pose_distance(bvh.frames[f], b.pose_at(f / 60.0)), 1e-3) << f;

  // A file without segment_keys (written before them, or stripped) has every segment refilled.
  nlohmann::json j = nlohmann::json::parse(df::test::read_text(d / "edited.json"));
  j.erase("segment_keys");
  df::test::write_text(d / "old.json", j.dump());
  r = run_cli(gen({"--keyposes", (d / "old.json").string(), "--no-cleanup", "-o", (d / "old_out.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("0 of " + std::to_string(n - 1) + " segments' curves kept"), std::string::npos) << r.err;
}

// An edit that turns a joint by about 180 degrees: the curves evaluate the key rotations with
// consecutive signs, so every key after it changes sign in the evaluation; the kept segments'
// offsets follow (steps.cpp canonicalize_key_signs) and the rest of the dance stays the same.
TEST(KeyposesCli, ATurnPast180DegreesStaysLocal) {
  TempDir d;
  auto r = run_cli(gen({"--seed", "5", "--no-cleanup", "-o", (d / "orig.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  df::curves::RawCurves raw = df::io::read_curves_json(d / "orig.json");
  const int n = raw.num_keys(), k = n / 3;
  // The joint (with children) whose rotations at keys k-1 and k+1 differ most; key k becomes (u - v) / |u - v|,
  // on the far side of v: dot(u, .) > 0 > dot(., v).
  int joint = 0;
  double best = 0;
  const auto& sk = df::motion::smpl_skeleton();
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    // A joint with children (a leaf's rotation moves no joint).
    if (std::find(sk.parents.begin(), sk.parents.end(), j) == sk.parents.end()) continue;
    const auto u = raw.key_poses[k - 1].local_rotations[j], v = raw.key_poses[k + 1].local_rotations[j];
    const double gap = std::sqrt((u.x - v.x) * (u.x - v.x) + (u.y - v.y) * (u.y - v.y) + (u.z - v.z) * (u.z - v.z) +
                                 (u.w - v.w) * (u.w - v.w));
    if (gap > best) best = gap, joint = j;
  }
  ASSERT_GT(best, 0.05);
  const auto u = raw.key_poses[k - 1].local_rotations[joint], v = raw.key_poses[k + 1].local_rotations[joint];
  df::motion::Quat q{(u.x - v.x) / best, (u.y - v.y) / best, (u.z - v.z) / best, (u.w - v.w) / best};
  ASSERT_GT(df::motion::dot(u, q), 0);
  ASSERT_LT(df::motion::dot(q, v), 0);
  raw.key_poses[k].local_rotations[joint] = q;
  df::io::write_curves_json(d / "edited.json", raw);
  r = run_cli(gen({"--keyposes", (d / "edited.json").string(), "--no-cleanup", "-o", (d / "new.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const df::curves::Curves a(df::io::read_curves_json(d / "orig.json")), b(df::io::read_curves_json(d / "new.json"));
  const double lo = raw.beat_times_s[k - 2], hi = raw.beat_times_s[k + 2];
  double outside = 0, inside = 0;
  for (int f = 0; f <= static_cast<int>(raw.beat_times_s.back() * 240); ++f) {
    const double t = f / 240.0, dist = pose_distance(a.pose_at(t), b.pose_at(t));
    (t < lo || t > hi ? outside : inside) = std::max(t < lo || t > hi ? outside : inside, dist);
  }
  EXPECT_LT(outside, 1e-12) << sk.names[joint];
  EXPECT_GT(inside, 0.01);
}

TEST(KeyposesCli, KeyPosesOfALongerSongAreRefused) {
  TempDir d;
  auto r = run_cli(gen({"-o", (d / "long.json").string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  df::test::write_click_wav(d / "short.wav", 3.0, 0.5);
  r = run_cli({"generate", (d / "short.wav").string(), "--model",
               (df::test::source_dir() / "models" / "danceformer-default.dfm").string(), "--keyposes",
               (d / "long.json").string(), "-o", (d / "out.glb").string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("long.json: its key poses run to 29.9"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("past the end of the song"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "out.glb"));
}

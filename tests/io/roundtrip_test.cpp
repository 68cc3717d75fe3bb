// Every writer / reader pair round-trips: the world joint positions read back are within
// 1e-4 m of the written ones at every frame.
#include <gtest/gtest.h>

#include "base/error.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"

using namespace df;
using namespace df::motion;
using df::test::max_position_error_m;
using df::test::random_clip;
using df::test::TempDir;

TEST(fk_test, rest_pose_gives_rest_joint_positions) {
  const auto& sk = smpl_skeleton();
  Pose rest;
  rest.root_translation_m = {0.1, 0.9, -0.2};
  const auto w = forward_kinematics(sk, rest);
  // Rest positions summed by hand along the chain pelvis -> hip -> knee -> ankle -> foot.
  const Vec3 foot = rest.root_translation_m + sk.rest_offsets_m[1] + sk.rest_offsets_m[4] +
                    sk.rest_offsets_m[7] + sk.rest_offsets_m[10];
  EXPECT_TRUE(test::near(w.positions_m[10], foot, 1e-12));
  const auto r = sk.rest_positions_m();
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(test::near(w.positions_m[j], r[j] + rest.root_translation_m, 1e-12)) << sk.names[j];
  }
}

class RoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(RoundTrip, world_positions_within_0_1_mm_at_every_frame) {
  TempDir dir;
  const auto clip = random_clip(90, 30, 7);
  const auto path = dir / ("motion." + GetParam());
  io::write_motion(path, clip);
  const auto back = io::read_motion(path);
  EXPECT_DOUBLE_EQ(back.fps, 30.0);
  ASSERT_EQ(back.num_frames(), clip.num_frames());
  EXPECT_LT(max_position_error_m(clip, back), 1e-4);
}

INSTANTIATE_TEST_SUITE_P(formats, RoundTrip, ::testing::Values("json", "bvh", "glb", "gltf"));

TEST(roundtrip_test, sixty_fps_and_large_rotations) {
  // Near-pi rotations and gimbal-lock-prone angles through every format.
  TempDir dir;
  auto clip = random_clip(61, 60, 11, 3.1);
  clip.frames[5].local_rotations[3] = from_axis_angle(Vec3{0, 1, 0}, M_PI / 2);   // ZYX gimbal lock
  clip.frames[6].local_rotations[3] = from_axis_angle(Vec3{0, 1, 0}, -M_PI / 2);
  for (const std::string ext : {"json", "bvh", "glb"}) {
    const auto path = dir / ("m." + ext);
    io::write_motion(path, clip);
    const auto back = io::read_motion(path);
    EXPECT_DOUBLE_EQ(back.fps, 60.0) << ext;
    ASSERT_EQ(back.num_frames(), clip.num_frames()) << ext;
    EXPECT_LT(max_position_error_m(clip, back), 1e-4) << ext;
  }
}

TEST(roundtrip_test, resampling_on_write) {
  TempDir dir;
  const auto clip = random_clip(61, 60, 3);  // 1 s
  io::WriteOptions opt;
  opt.fps = 30;
  io::write_motion(dir / "m.json", clip, opt);
  const auto back = io::read_motion(dir / "m.json");
  EXPECT_DOUBLE_EQ(back.fps, 30.0);
  ASSERT_EQ(back.num_frames(), 31);
  // Frame k at 30 fps is frame 2k at 60 fps.
  MotionClip every_other;
  every_other.fps = 30;
  for (int k = 0; k < 31; ++k) every_other.frames.push_back(clip.frames[2 * k]);
  EXPECT_LT(max_position_error_m(every_other, back), 1e-4);
}

TEST(roundtrip_test, json_reads_joint_columns_by_name) {
  // A file whose joints are listed in another order is read by name.
  TempDir dir;
  const auto clip = random_clip(3, 30, 5);
  auto doc = nlohmann::json::parse(io::json_motion_text(clip));
  std::swap(doc["skeleton"]["joints"][1], doc["skeleton"]["joints"][2]);
  for (auto& fr : doc["rotations_xyzw"]) std::swap(fr[1], fr[2]);
  const auto back = io::parse_json_motion(doc.dump(), "swapped.json");
  EXPECT_LT(max_position_error_m(clip, back), 1e-6);
}

TEST(roundtrip_test, unknown_format_is_a_usage_error) {
  TempDir dir;
  const auto clip = random_clip(3, 30, 5);
  try {
    io::write_motion(dir / "m.abc", clip);
    FAIL() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kUsage);
    EXPECT_NE(std::string(e.what()).find("m.abc"), std::string::npos);
  }
  EXPECT_TRUE(dir.files().empty());
  EXPECT_EQ(io::parse_motion_format("AIST"), io::MotionFormat::kAist);
  EXPECT_THROW(io::parse_motion_format("fbx"), df::Error);  // written (write_motion), not read
}

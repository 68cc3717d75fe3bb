#include "motion/skeleton.h"

#include <gtest/gtest.h>

#include <string>

#include "motion/clip.h"
#include "base/error.h"
#include "motion/keyframes.h"
#include "test_util.h"

using namespace df::motion;
using df::test::near;

TEST(skeleton_test, table_is_topological_and_named) {
  const auto& s = smpl_skeleton();
  EXPECT_EQ(s.parents[0], kNoParent);
  for (int j = 1; j < kNumJoints; ++j) EXPECT_LT(s.parents[j], j);
  EXPECT_EQ(s.names[0], "Pelvis");
  EXPECT_EQ(s.names[23], "R_Hand");
  EXPECT_EQ(s.find("L_Wrist"), 20);
  EXPECT_EQ(s.find("left_wrist"), 20);
  EXPECT_EQ(s.find("m_avg_R_Knee"), 5);
  EXPECT_FALSE(s.find("Tail").has_value());
  // SMPL's frame: the character's left is +x, up is +y, the feet point to +z.
  EXPECT_GT(s.rest_offsets_m[1].x, 0);
  EXPECT_LT(s.rest_offsets_m[2].x, 0);
  EXPECT_GT(s.rest_offsets_m[10].z, 0);
  EXPECT_EQ(s.levels().front(), std::vector<int>{0});
  int count = 0;
  for (const auto& level : s.levels()) count += static_cast<int>(level.size());
  EXPECT_EQ(count, kNumJoints);
}

TEST(fk_test, rest_pose_gives_rest_positions) {
  const auto& s = smpl_skeleton();
  Pose p;
  p.root_translation_m = {0.5, 0.9, -1.0};
  const auto w = forward_kinematics(s, p);
  const auto rest = s.rest_positions_m();
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(near(w.positions_m[j], rest[j] + p.root_translation_m, 1e-12)) << s.names[j];
  }
  // Worked by hand: the left knee is pelvis + hip offset + knee offset.
  EXPECT_TRUE(near(w.positions_m[4],
                   Vec3{0.5 + 0.05858135 + 0.04345142, 0.9 - 0.08228004 - 0.38646945,
                        -1.0 - 0.01766408 + 0.008037},
                   1e-12));
}

TEST(fk_test, rotation_at_a_joint_moves_only_its_subtree) {
  const auto& s = smpl_skeleton();
  Pose p;
  p.local_rotations[18] = from_axis_angle(Vec3{0, 0, 1}, 1.0);  // L_Elbow
  const auto w = forward_kinematics(s, p);
  const auto rest = s.rest_positions_m();
  for (int j = 0; j < kNumJoints; ++j) {
    const bool below_elbow = j == 20 || j == 22;
    if (below_elbow) {
      EXPECT_FALSE(near(w.positions_m[j], rest[j], 1e-6)) << s.names[j];
    } else {
      EXPECT_TRUE(near(w.positions_m[j], rest[j], 1e-12)) << s.names[j];
    }
  }
  // The wrist turned 1 rad about z around the elbow.
  const Vec3 arm = rest[20] - rest[18];
  EXPECT_TRUE(near(w.positions_m[20], rest[18] + rotate(p.local_rotations[18], arm), 1e-12));
  // world_to_local inverts the rotation part of FK.
  const auto local = world_to_local(s, w.rotations);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(df::test::same_rotation(local[j], p.local_rotations[j], 1e-12));
  }
}

TEST(clip_test, validate_names_the_problem) {
  MotionClip c;
  c.fps = 30;
  EXPECT_NE(c.validation_error().find("no frames"), std::string::npos);
  c.frames.resize(3);
  EXPECT_EQ(c.validation_error(), "");
  c.frames[1].local_rotations[5] = Quat{0, 0, 0, 2};
  EXPECT_NE(c.validation_error().find("R_Knee"), std::string::npos);
  c.frames[1].local_rotations[5] = Quat{0, 0, 0, NAN};
  EXPECT_NE(c.validation_error().find("not finite"), std::string::npos);
  try {
    c.validate("x.json");
    FAIL() << "validate did not throw";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("x.json: frame 1"), std::string::npos);
  }
  c.fps = 0;
  EXPECT_NE(c.validation_error().find("frame rate"), std::string::npos);
}

TEST(clip_test, sample_and_resample) {
  MotionClip c;
  c.fps = 10;
  c.frames.resize(11);
  for (int t = 0; t <= 10; ++t) {
    c.frames[t].root_translation_m = {0.1 * t, 0, 0};
    c.frames[t].local_rotations[3] = from_axis_angle(Vec3{1, 0, 0}, 0.1 * t);
  }
  EXPECT_DOUBLE_EQ(c.duration_s(), 1.0);
  const Pose mid = c.sample(0.55);
  EXPECT_TRUE(near(mid.root_translation_m, Vec3{0.55, 0, 0}, 1e-12));
  EXPECT_TRUE(df::test::same_rotation(mid.local_rotations[3], from_axis_angle(Vec3{1, 0, 0}, 0.55), 1e-12));
  const MotionClip r = c.resampled(30);
  EXPECT_EQ(r.num_frames(), 31);
  EXPECT_DOUBLE_EQ(r.duration_s(), 1.0);
  EXPECT_TRUE(near(r.frames[30].root_translation_m, Vec3{1.0, 0, 0}, 1e-12));
}

TEST(keyframes_test, from_clip_is_valid_and_canonical) {
  MotionClip c;
  c.fps = 25;
  c.frames.resize(4);
  c.frames[2].local_rotations[7] = Quat{0, 0, 0, -1};  // the identity with the other sign
  const Keyframes k = keyframes_from_clip(c);
  EXPECT_EQ(k.validation_error(), "");
  EXPECT_EQ(k.rotations[7].values[2].w, 1.0);
  EXPECT_DOUBLE_EQ(k.duration_s(), 3.0 / 25);
  Keyframes bad = k;
  bad.rotations[0].times_s[2] = bad.rotations[0].times_s[1];
  EXPECT_NE(bad.validation_error().find("not increasing"), std::string::npos);
}

TEST(skeleton_test, mirrored_pose_is_the_reflection_with_sides_swapped) {
  const auto& s = smpl_skeleton();
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(mirror_joint(mirror_joint(j)), j);
    const std::string_view n = s.names[j], m = s.names[mirror_joint(j)];
    if (n.rfind("L_", 0) == 0) EXPECT_EQ(m, "R_" + std::string(n.substr(2)));
    else if (n.rfind("R_", 0) == 0) EXPECT_EQ(m, "L_" + std::string(n.substr(2)));
    else EXPECT_EQ(m, n);
  }
  Pose p;
  p.root_translation_m = {0.3, 0.9, -0.2};
  p.local_rotations[0] = from_axis_angle(Vec3{0.1, 0.7, -0.2});
  p.local_rotations[1] = from_axis_angle(Vec3{-0.6, 0.2, 0.3});   // L_Hip
  p.local_rotations[5] = from_axis_angle(Vec3{0.9, 0, 0});        // R_Knee
  p.local_rotations[16] = from_axis_angle(Vec3{0.2, 0.4, -0.8});  // L_Shoulder
  const auto w = forward_kinematics(s, p).positions_m;
  const auto wm = forward_kinematics(s, mirrored(p)).positions_m;
  // The SMPL mean skeleton's two sides differ by up to about 1.5 cm per bone chain.
  for (int j = 0; j < kNumJoints; ++j) {
    const Vec3 want{-w[mirror_joint(j)].x, w[mirror_joint(j)].y, w[mirror_joint(j)].z};
    EXPECT_LT(norm(wm[j] - want), 0.03) << s.names[j];
  }
  const Pose back = mirrored(mirrored(p));
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(back.local_rotations[j], p.local_rotations[j]);
}

// The BVH reader on hierarchies not written by us (other names, channel orders, units), with
// expected positions worked out by hand; and its errors.
#include <gtest/gtest.h>

#include "base/error.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"

using namespace df;
using namespace df::motion;

namespace {

// mint-style names (../shared/docs/SPECS.md §5.3), centimetres, XYZ channel order, 25 fps, hands etc. absent.
std::string foreign_bvh(const std::string& frames) {
  return "HIERARCHY\n"
         "ROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n"
         "  JOINT LeftHip\n  {\n    OFFSET 10 -10 0\n    CHANNELS 3 Xrotation Yrotation Zrotation\n"
         "    JOINT LeftKnee\n    {\n      OFFSET 0 -40 0\n      CHANNELS 3 Xrotation Yrotation Zrotation\n"
         "      End Site\n      {\n        OFFSET 0 -40 0\n      }\n    }\n  }\n"
         "  JOINT Waist\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "    End Site\n    {\n      OFFSET 0 10 0\n    }\n  }\n}\n"
         "MOTION\nFrames: 3\nFrame Time: 0.04\n" + frames;
}

// R_y(90 deg): (x, y, z) -> (z, y, -x); R_x(90 deg): (x, y, z) -> (x, -z, y).
Vec3 ry90(const Vec3& v) { return {v.z, v.y, -v.x}; }
Vec3 rx90(const Vec3& v) { return {v.x, -v.z, v.y}; }

std::string error_of(const std::string& text, const std::string& name = "bad.bvh") {
  try {
    io::parse_bvh(text, name);
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST(bvh_test, foreign_hierarchy_maps_by_name_with_hand_worked_positions) {
  const std::string frames =
      // root pos (cm)   root XYZ rot   LeftHip XYZ   LeftKnee XYZ   Waist ZXY
      "100 90 0   0 0 0    0 0 0    0 0 0    0 0 0\n"
      "0 90 0     0 90 0   90 0 0   0 0 0    0 0 0\n"
      "0 90 0     0 0 0    90 90 0  0 0 0    0 0 0\n";
  const auto clip = io::parse_bvh(foreign_bvh(frames), "foreign.bvh");
  EXPECT_DOUBLE_EQ(clip.fps, 25.0);
  ASSERT_EQ(clip.num_frames(), 3);
  const auto& sk = smpl_skeleton();
  const auto& o = sk.rest_offsets_m;
  // Frame 0: rest pose at (1, 0.9, 0) m (centimetres detected from the skeleton's size).
  auto w = forward_kinematics(sk, clip.frames[0]);
  EXPECT_TRUE(test::near(w.positions_m[0], Vec3{1, 0.9, 0}, 1e-9));
  EXPECT_TRUE(test::near(w.positions_m[4], Vec3{1, 0.9, 0} + o[1] + o[4], 1e-9));
  // Frame 1: pelvis turned 90 deg about y, hip 90 deg about x (knee, waist at zero).
  w = forward_kinematics(sk, clip.frames[1]);
  const Vec3 root{0, 0.9, 0};
  const Vec3 hip = root + ry90(o[1]);
  EXPECT_TRUE(test::near(w.positions_m[1], hip, 1e-9));
  EXPECT_TRUE(test::near(w.positions_m[4], hip + ry90(rx90(o[4])), 1e-9));
  EXPECT_TRUE(test::near(w.positions_m[3], root + ry90(o[3]), 1e-9));
  // Frame 2: hip "Xrotation 90 Yrotation 90" in listed order is Rx(90) * Ry(90).
  w = forward_kinematics(sk, clip.frames[2]);
  EXPECT_TRUE(test::near(w.positions_m[4], root + o[1] + rx90(ry90(o[4])), 1e-9));
  // Joints absent from the file keep identity local rotations.
  EXPECT_TRUE(test::same_rotation(clip.frames[2].local_rotations[22], Quat::identity(), 1e-12));
}

TEST(bvh_test, our_writer_uses_the_smpl_hierarchy_zyx_channels_and_centimetres) {
  const auto clip = test::random_clip(4, 30, 3);
  const std::string text = io::bvh_text(clip);
  EXPECT_NE(text.find("ROOT Pelvis"), std::string::npos);
  EXPECT_NE(text.find("JOINT L_Hip"), std::string::npos);
  EXPECT_NE(text.find("CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"), std::string::npos);
  EXPECT_NE(text.find("Frames: 4"), std::string::npos);
  // L_Hip offset in cm.
  EXPECT_NE(text.find("OFFSET 5.858135 -8.228004 -1.766408"), std::string::npos);
  const auto back = io::parse_bvh(text, "ours.bvh");
  EXPECT_LT(test::max_position_error_m(clip, back), 1e-6);
}

TEST(bvh_test, errors_name_the_file_and_the_problem) {
  const std::string ok_frames = "0 90 0 0 0 0 0 0 0 0 0 0 0 0 0\n0 90 0 0 0 0 0 0 0 0 0 0 0 0 0\n0 90 0 0 0 0 0 0 0 0 0 0 0 0 0\n";
  // Unknown joint.
  std::string t = foreign_bvh(ok_frames);
  t.replace(t.find("Waist"), 5, "Tail");
  auto e = error_of(t);
  EXPECT_NE(e.find("bad.bvh"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown joint name \"Tail\""), std::string::npos) << e;
  // A knee under the waist: SMPL's hierarchy is broken.
  t = foreign_bvh(ok_frames);
  t.replace(t.find("LeftKnee"), 8, "Chest__");
  t.replace(t.find("Waist"), 5, "LeftKnee");
  t.replace(t.find("Chest__"), 7, "Chest");
  e = error_of(t);
  EXPECT_NE(e.find("broken hierarchy"), std::string::npos) << e;
  // A missing closing brace.
  t = foreign_bvh(ok_frames);
  t.erase(t.rfind("}\nMOTION"), 1);
  e = error_of(t);
  EXPECT_NE(e.find("broken hierarchy"), std::string::npos) << e;
  // Truncated motion.
  e = error_of(foreign_bvh("0 90 0 0 0 0\n"));
  EXPECT_NE(e.find("truncated motion"), std::string::npos) << e;
  // Garbage values, bad channels, empty file.
  e = error_of(foreign_bvh(std::string(ok_frames).replace(2, 2, "xx")));
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
  t = foreign_bvh(ok_frames);
  t.replace(t.find("Xrotation Yrotation Zrotation\n    JOINT"), 9, "Wrotation");
  e = error_of(t);
  EXPECT_NE(e.find("unknown channel"), std::string::npos) << e;
  e = error_of("");
  EXPECT_NE(e.find("empty"), std::string::npos) << e;
  e = error_of("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0");
  EXPECT_NE(e.find("unexpected end of file"), std::string::npos) << e;
}

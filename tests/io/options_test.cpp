// validate() of the writers' options: a bad field is a usage error naming it, checked at the
// entry of the writer that takes the options (no file written).
#include <gtest/gtest.h>

#include "io/formats.h"
#include "io/motion_io.h"
#include "options_checks.h"
#include "test_util.h"

using df::test::expect_usage_error_naming;
using df::test::still_clip;

namespace {

const auto kBadRig = static_cast<df::motion::Rig>(17);

}  // namespace

TEST(io_options_test, defaults_are_valid) {
  EXPECT_NO_THROW(df::io::WriteOptions{}.validate());
  EXPECT_NO_THROW(df::io::GltfOptions{}.validate());
  EXPECT_NO_THROW(df::io::BvhOptions{}.validate());
  EXPECT_NO_THROW(df::io::FbxOptions{}.validate());
}

TEST(io_options_test, write_motion_rejects_a_bad_fps_and_rig) {
  df::test::TempDir tmp;
  df::io::WriteOptions o;
  o.fps = -5;
  expect_usage_error_naming("fps", [&] { df::io::write_motion(tmp / "a.bvh", still_clip(4), o); });
  o = {};
  o.rig = kBadRig;
  expect_usage_error_naming("rig", [&] { df::io::write_motion(tmp / "a.glb", still_clip(4), o); });
  EXPECT_TRUE(tmp.files().empty());
}

TEST(io_options_test, write_gltf_rejects_a_bad_rig) {
  df::test::TempDir tmp;
  df::io::GltfOptions o;
  o.rig = kBadRig;
  expect_usage_error_naming("rig", [&] { df::io::write_gltf(tmp / "a.glb", still_clip(4), o); });
  EXPECT_TRUE(tmp.files().empty());
}

TEST(io_options_test, bvh_text_rejects_a_bad_rig) {
  df::io::BvhOptions o;
  o.rig = kBadRig;
  expect_usage_error_naming("rig", [&] { df::io::bvh_text(still_clip(4), o); });
}

TEST(io_options_test, fbx_bytes_rejects_bad_fields) {
  df::io::FbxOptions o;
  o.zlib_level = 12;
  expect_usage_error_naming("zlib_level", [&] { df::io::fbx_bytes(still_clip(4), o); });
  o = {};
  o.root_name.clear();
  expect_usage_error_naming("root_name", [&] { df::io::fbx_bytes(still_clip(4), o); });
  o = {};
  o.rig = kBadRig;
  expect_usage_error_naming("rig", [&] { df::io::fbx_bytes(still_clip(4), o); });
}

// RenderOptions / VideoOptions::validate: a bad field is a usage error naming it, checked at the
// entry of the functions that take them.
#include <gtest/gtest.h>

#include <cmath>

#include "options_checks.h"
#include "render/render.h"
#include "test_util.h"

using df::test::expect_usage_error_naming;

TEST(render_options_test, defaults_are_valid) {
  EXPECT_NO_THROW(df::render::RenderOptions{}.validate());
  df::render::VideoOptions v;
  v.duration_s = 1;
  EXPECT_NO_THROW(v.validate());
}

TEST(render_options_test, each_bad_render_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::render::RenderOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::render::pose_camera(df::motion::Pose{}, o); });
  };
  bad("width", [](auto& o) { o.width = 8; });
  bad("height", [](auto& o) { o.height = 9000; });
  bad("fov_y_deg", [](auto& o) { o.fov_y_deg = 180; });
  bad("elevation_deg", [](auto& o) { o.elevation_deg = 90; });
  bad("margin", [](auto& o) { o.margin = 0.5; });
  bad("follow_sigma_s", [](auto& o) { o.follow_sigma_s = NAN; });
}

TEST(render_options_test, each_bad_video_field_is_named) {
  df::test::TempDir tmp;
  auto bad = [&](const char* field, auto set) {
    df::render::VideoOptions o;
    o.duration_s = 1;
    set(o);
    expect_usage_error_naming(field, [&] {
      df::render::write_preview(tmp / "a.mp4", [](double) { return df::motion::Pose{}; }, o);
    });
  };
  bad("fps", [](auto& o) { o.fps = 0; });
  bad("duration_s", [](auto& o) { o.duration_s = -1; });
  bad("ffmpeg", [](auto& o) { o.ffmpeg.clear(); });
  bad("crf", [](auto& o) { o.crf = 60; });
  EXPECT_TRUE(tmp.files().empty());
}

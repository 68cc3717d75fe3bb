// validate() of RetargetOptions, AlignmentOptions and PrepareOptions: a bad field is a usage error
// naming it, checked at the entry of the function that takes the options (nothing written).
#include <gtest/gtest.h>

#include <cmath>

#include "data/alignment.h"
#include "data/dwm.h"
#include "data/prepare.h"
#include "options_checks.h"
#include "test_util.h"

using df::test::expect_usage_error_naming;

TEST(data_options_test, defaults_are_valid) {
  EXPECT_NO_THROW(df::data::RetargetOptions{}.validate());
  EXPECT_NO_THROW(df::data::AlignmentOptions{}.validate());
  df::data::PrepareOptions p;
  p.output = "x.dfdata";
  EXPECT_NO_THROW(p.validate());
}

TEST(data_options_test, each_bad_retarget_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::data::RetargetOptions o;
    set(o);
    // The options are checked before the (missing) folder is read.
    expect_usage_error_naming(field, [&] { df::data::read_dwm_motion("/nonexistent/pair", o); });
  };
  bad("floor_window_s", [](auto& o) { o.floor_window_s = 0; });
  bad("floor_percentile", [](auto& o) { o.floor_percentile = 1.5; });
  bad("floor_smooth_s", [](auto& o) { o.floor_smooth_s = -1; });
}

TEST(data_options_test, each_bad_alignment_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::data::AlignmentOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::data::estimate_alignment({1, 2}, {1, 2, 1}, 25, 0, o); });
  };
  bad("min_scale", [](auto& o) { o.min_scale = 1.5; });
  bad("scale_step", [](auto& o) { o.scale_step = 0; });
  bad("max_offset_s", [](auto& o) { o.max_offset_s = -1; });
  bad("offset_step_s", [](auto& o) { o.offset_step_s = NAN; });
  bad("sigma_s", [](auto& o) { o.sigma_s = 0; });
}

TEST(data_options_test, each_bad_prepare_field_is_named) {
  df::test::TempDir tmp;
  auto bad = [&](const char* field, auto set) {
    df::data::PrepareOptions o;
    o.source_dir = tmp / "none";
    o.output = tmp / "out.dfdata";
    set(o);
    expect_usage_error_naming(field, [&] { df::data::prepare_dataset(o); });
  };
  bad("num_threads", [](auto& o) { o.num_threads = 0; });
  bad("output", [](auto& o) { o.output.clear(); });
  bad("sigma_s", [](auto& o) { o.alignment.sigma_s = -1; });
  bad("huber_floor", [](auto& o) { o.fit.huber_floor = -1; });
  bad("floor_percentile", [](auto& o) { o.retarget.floor_percentile = -0.1; });
  EXPECT_TRUE(tmp.files().empty());
}

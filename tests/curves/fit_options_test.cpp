// FitOptions::validate: each bad field is a usage error naming it; fit_curves checks at entry.
#include <gtest/gtest.h>

#include <cmath>

#include "curves/fit.h"
#include "options_checks.h"

using df::test::expect_usage_error_naming;
using df::test::still_clip;

TEST(fit_options_test, defaults_are_valid) { EXPECT_NO_THROW(df::curves::FitOptions{}.validate()); }

TEST(fit_options_test, fit_curves_rejects_a_bad_knot_margin) {
  df::curves::FitOptions o;
  o.knot_margin = 0.4;
  expect_usage_error_naming("knot_margin", [&] { df::curves::fit_curves(still_clip(31), {0, 0.5, 1}, o); });
}

TEST(fit_options_test, each_bad_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::curves::FitOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { o.validate(); });
  };
  bad("knot_margin", [](auto& o) { o.knot_margin = 0.001; });
  bad("max_iterations", [](auto& o) { o.max_iterations = -1; });
  bad("num_threads", [](auto& o) { o.num_threads = -2; });
  bad("relative_tolerance", [](auto& o) { o.relative_tolerance = NAN; });
  bad("huber_k", [](auto& o) { o.huber_k = -1; });
  bad("huber_floor", [](auto& o) { o.huber_floor = 0; });
}

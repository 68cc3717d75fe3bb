// FrechetOptions and MetricsOptions::validate: a bad field is a usage error naming it, checked at
// the entry of the functions that take them.
#include <gtest/gtest.h>

#include <cmath>

#include "eval/frechet.h"
#include "eval/motion_metrics.h"
#include "options_checks.h"

using df::test::expect_usage_error_naming;

TEST(frechet_options_test, defaults_are_valid) { EXPECT_NO_THROW(df::eval::FrechetOptions{}.validate()); }

TEST(frechet_options_test, bad_eps_is_named) {
  const std::vector<std::vector<double>> a = {{0, 1}, {1, 0}, {1, 1}}, b = {{0, 0}, {2, 1}, {1, 3}};
  df::eval::FrechetOptions o;
  o.eps = 0;
  expect_usage_error_naming("eps", [&] { df::eval::frechet_distance(a, b, o); });
  o.eps = NAN;
  expect_usage_error_naming("eps", [&] {
    df::eval::frechet_distance_detailed(df::eval::fit_gaussian(a), df::eval::fit_gaussian(b), o);
  });
}

TEST(metrics_options_test, each_bad_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::eval::MetricsOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::eval::evaluate_systems({}, {}, o); });
  };
  bad("fps", [](auto& o) { o.fps = 0; });
  bad("bc_sigma_s", [](auto& o) { o.bc_sigma_s = -1; });
  bad("bc_speed_smoothing_s", [](auto& o) { o.bc_speed_smoothing_s = NAN; });
  bad("foot_skating_speed_m_per_s", [](auto& o) { o.foot_skating_speed_m_per_s = 0; });
  bad("fd_eps", [](auto& o) { o.fd_eps = 0; });
}

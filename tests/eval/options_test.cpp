// FrechetOptions::validate: a bad eps is a usage error naming it, checked at entry.
#include <gtest/gtest.h>

#include <cmath>

#include "eval/frechet.h"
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

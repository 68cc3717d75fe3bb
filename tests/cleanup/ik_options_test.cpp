// LegIkOptions::validate: a bad field is a usage error naming it, checked at the entry of
// solve_leg and leg_reach.
#include <gtest/gtest.h>

#include "cleanup/ik.h"
#include "options_checks.h"

using df::test::expect_usage_error_naming;

TEST(ik_options_test, defaults_are_valid) { EXPECT_NO_THROW(df::cleanup::LegIkOptions{}.validate()); }

TEST(ik_options_test, each_bad_field_is_named) {
  df::motion::Pose pose;
  df::cleanup::LegIkOptions o;
  o.max_flexion_rad = 4;  // beyond pi
  expect_usage_error_naming("max_flexion_rad",
                            [&] { df::cleanup::solve_leg(pose, df::cleanup::kLeftLeg, {0, 0, 0}, nullptr, o); });
  o = {};
  o.min_flexion_rad = o.max_flexion_rad;  // min must stay below max
  expect_usage_error_naming("min_flexion_rad", [&] { df::cleanup::leg_reach(pose, df::cleanup::kLeftLeg, o); });
  o = {};
  o.max_extension = 1.5;
  expect_usage_error_naming("max_extension", [&] { df::cleanup::leg_reach(pose, df::cleanup::kRightLeg, o); });
}

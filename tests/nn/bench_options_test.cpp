// BenchOptions::validate: each bad field is a usage error naming it.
#include <gtest/gtest.h>

#include "nn/bench.h"
#include "options_checks.h"

using df::test::expect_usage_error_naming;

TEST(bench_options_test, defaults_are_valid) { EXPECT_NO_THROW(df::nn::BenchOptions{}.validate()); }

TEST(bench_options_test, each_bad_field_is_named) {
  auto bad = [](const char* field, auto set) {
    df::nn::BenchOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { o.validate(); });
  };
  bad("size", [](auto& o) { o.size = "huge"; });
  bad("beats", [](auto& o) { o.beats = 1; });
  bad("repeats", [](auto& o) { o.repeats = 0; });
  bad("threads", [](auto& o) { o.threads = -1; });
  bad("matmul_n", [](auto& o) { o.matmul_n = 8; });
}

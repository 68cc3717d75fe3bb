// The fixed inputs of the golden runtime values (tests/model/golden_test.cpp), shared with
// tests/nn, which checks the same values on the LibTorch networks. Header-only.
#pragma once

#include <cstdint>
#include <vector>

#include "audio/features.h"

namespace df::test {

inline constexpr int kGoldenBeats = 4;       // key poses; kGoldenBeats - 1 segments
inline constexpr int kGoldenLongBeats = 70;  // more than one chunk of 64 decoder steps
inline constexpr std::uint64_t kGoldenSeed = 3;

// ref: splitmix64 (Steele, Lea, Flood 2014).
struct SplitMix {
  std::uint64_t state;
  explicit SplitMix(std::uint64_t seed) : state(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  float uniform(float lo, float hi) {
    return lo + (hi - lo) * static_cast<float>(static_cast<double>(next() >> 11) / 9007199254740992.0);
  }
};

// n raw step features in [-2, 2] from `seed`.
inline std::vector<audio::StepFeatures> golden_step_features(int n, std::uint64_t seed) {
  SplitMix rng(seed);
  std::vector<audio::StepFeatures> v(static_cast<size_t>(n));
  for (auto& f : v)
    for (auto& x : f) x = rng.uniform(-2.0f, 2.0f);
  return v;
}

}  // namespace df::test

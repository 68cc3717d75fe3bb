// The weights' arena (base/arena.h): aligned, zero-filled, distinct spans that keep their values,
// copies, and further blocks past the expected size.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <new>
#include <numeric>
#include <vector>

#include "base/arena.h"

namespace df {
namespace {

TEST(FloatArena, SpansAreAlignedZeroFilledAndDisjoint) {
  FloatArena a(1000);
  const std::span<float> x = a.take(3), y = a.take(17), z = a.take(0);
  // The first span starts a 2 MiB block: where the kernel can back the arena with huge pages.
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(x.data()) % (std::uintptr_t{2} << 20), 0u);
  for (const auto& s : {x, y, z}) EXPECT_EQ(reinterpret_cast<std::uintptr_t>(s.data()) % 64, 0u);
  EXPECT_EQ(x.size(), 3u);
  EXPECT_EQ(y.size(), 17u);
  EXPECT_EQ(z.size(), 0u);
  for (float v : y) EXPECT_EQ(v, 0.f);
  std::iota(x.begin(), x.end(), 1.f);
  std::iota(y.begin(), y.end(), 100.f);
  EXPECT_GE(y.data(), x.data() + x.size());  // no overlap: writing y left x alone
  EXPECT_EQ(x[2], 3.f);
  EXPECT_EQ(y[16], 116.f);
}

TEST(FloatArena, CopyHoldsTheValues) {
  FloatArena a(8);
  const std::vector<float> v{1.5f, -2.f, 3.25f};
  const std::span<float> c = a.copy(v);
  ASSERT_EQ(c.size(), v.size());
  EXPECT_NE(c.data(), v.data());
  for (size_t i = 0; i < v.size(); ++i) EXPECT_EQ(c[i], v[i]);
}

TEST(FloatArena, GrowsPastTheExpectedSizeWithoutMovingEarlierSpans) {
  FloatArena a(16);
  const std::size_t first = a.mapped_bytes();
  const std::span<float> early = a.take(16);
  early[15] = 7.f;
  // Larger than the first block (2 MiB usable): a second block; the first span is untouched.
  const std::span<float> big = a.take(std::size_t{1} << 20);
  big[big.size() - 1] = 9.f;
  EXPECT_GT(a.mapped_bytes(), first);
  EXPECT_EQ(early[15], 7.f);
  EXPECT_EQ(big[big.size() - 1], 9.f);
  FloatArena empty(0);
  EXPECT_EQ(empty.mapped_bytes(), 0u);
  EXPECT_EQ(empty.take(5).size(), 5u);
  // Sizes whose byte count would overflow are refused, not wrapped into a short block.
  EXPECT_THROW(empty.take(std::numeric_limits<std::size_t>::max() / 2), std::bad_alloc);
}

}  // namespace
}  // namespace df

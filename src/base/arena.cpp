#include "base/arena.h"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <new>

namespace df {

namespace {

constexpr std::size_t kHugePage = std::size_t{2} << 20;  // x86-64's PMD size (arm64's with 4 KiB pages)
constexpr std::size_t kAlign = 64;                          // a cache line: SIMD loads never split

std::size_t round_up(std::size_t n, std::size_t to) { return (n + to - 1) / to * to; }

// Requests beyond this many bytes would overflow the size arithmetic below.
constexpr std::size_t kMaxBytes = (std::numeric_limits<std::size_t>::max() / 4) - 2 * kHugePage;

std::size_t float_bytes(std::size_t n) {
  if (n > kMaxBytes / sizeof(float)) throw std::bad_alloc();
  return n * sizeof(float);
}

}  // namespace

FloatArena::FloatArena(std::size_t expected_floats) {
  if (expected_floats > 0) add_block(float_bytes(expected_floats));
}

FloatArena::~FloatArena() {
  for (const Block& b : blocks_) ::munmap(b.base, b.bytes);
}

void FloatArena::add_block(std::size_t min_bytes) {
  // Mapped one huge page larger than needed so that the usable part can start on a 2 MiB
  // boundary, where the kernel can back it with huge pages.
  const std::size_t usable = round_up(std::max(min_bytes, kAlign), kHugePage);
  const std::size_t bytes = usable + kHugePage;
  blocks_.reserve(blocks_.size() + 1);  // so that recording the mapping cannot throw
  void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
  const auto addr = reinterpret_cast<std::uintptr_t>(p);
  const std::size_t offset = round_up(addr, kHugePage) - addr;
  advise_huge_pages(p, bytes);  // the 2 MiB-aligned part (advice: failure is harmless)
  blocks_.push_back({p, bytes, offset, usable, 0});
}

void advise_huge_pages(void* p, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
  const auto addr = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = round_up(addr, kHugePage), end = (addr + bytes) / kHugePage * kHugePage;
  if (end > first) ::madvise(reinterpret_cast<void*>(first), end - first, MADV_HUGEPAGE);
#else
  (void)p, (void)bytes;
#endif
}

std::span<float> FloatArena::take(std::size_t n) {
  const std::size_t need = round_up(float_bytes(std::max<std::size_t>(n, 1)), kAlign);
  if (blocks_.empty() || blocks_.back().used + need > blocks_.back().usable) add_block(need);
  Block& b = blocks_.back();
  auto* p = reinterpret_cast<float*>(static_cast<char*>(b.base) + b.aligned_offset + b.used);
  b.used += need;
  return {p, n};  // anonymous memory is zero-filled
}

std::span<float> FloatArena::copy(std::span<const float> values) {
  const std::span<float> out = take(values.size());
  if (!values.empty()) std::memcpy(out.data(), values.data(), values.size_bytes());
  return out;
}

std::size_t FloatArena::mapped_bytes() const {
  std::size_t s = 0;
  for (const Block& b : blocks_) s += b.bytes;
  return s;
}

std::size_t FloatArena::used_bytes() const {
  std::size_t n = 0;
  for (const Block& b : blocks_) n += b.used;
  return n;
}

}  // namespace df

// A bump arena of floats in transparent huge pages, for weights that are written once at a
// model's load and then only read (model/runtime.cpp). A fresh process pays for every 4 KiB page
// it touches the first time: on this project's paravirtualised VMs a model's 10 MB of freshly
// allocated weights cost about 2 500 page faults and 15-20 ms (docs/PERFORMANCE.md "Model
// load"); in 2 MiB pages (Linux THP, madvise(MADV_HUGEPAGE)) they cost five. Where the kernel
// gives no huge pages the memory is ordinary anonymous memory.
//
//   df::FloatArena arena(n_floats_expected);
//   std::span<float> w = arena.take(n);          // zero-filled, 64-byte aligned
//   std::span<float> b = arena.copy(values);     // a copy of values
//
// The spans stay valid until the arena is destroyed; the arena is neither copyable nor movable,
// so they cannot outlive it by a move. Requests beyond the expected size get further blocks.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

namespace df {

class FloatArena {
 public:
  explicit FloatArena(std::size_t expected_floats);
  ~FloatArena();
  FloatArena(const FloatArena&) = delete;
  FloatArena& operator=(const FloatArena&) = delete;

  std::span<float> take(std::size_t n);
  std::span<float> copy(std::span<const float> values);
  // Bytes mapped in all blocks (for tests and reports).
  std::size_t mapped_bytes() const;
  // Bytes handed out by take / copy (with their alignment) in all blocks.
  std::size_t used_bytes() const;

 private:
  struct Block {
    void* base = nullptr;       // the mapping
    std::size_t bytes = 0;      // its length
    std::size_t aligned_offset = 0, usable = 0, used = 0;  // the 2 MiB-aligned part and its use
  };
  void add_block(std::size_t min_bytes);
  std::vector<Block> blocks_;
};

// Advice that the whole 2 MiB pages inside [p, p + bytes), anonymous memory not yet written
// (a large vector's reserved buffer), be backed by transparent huge pages when first written:
// one fault per 2 MiB instead of 512. Harmless where the kernel has none or the range holds no
// whole huge page; the memory stays the caller's.
void advise_huge_pages(void* p, std::size_t bytes);

}  // namespace df

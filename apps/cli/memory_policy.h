// glibc's heap settings for the command line (docs/PERFORMANCE.md "A dance from a song" and
// "Long work"). A library does not change its host's allocator; the command does.
//
// Long songs: every array of 1 MiB and more is mapped and unmapped on its own (main() at start),
// so that a stage's arrays go back to the system when freed instead of glibc's adaptive
// threshold keeping them in the heap (a 1-hour song: peak RSS 520 -> 500 MB).
// Short songs: each such array is then fresh memory whose pages the kernel faults in and zeroes
// (4 400 page faults for the bundled 30 s example, about 5 us each on this project's VMs), so
// arrays of up to 64 MiB come from the heap and freed memory stays for the next stage; 32 MiB of
// the heap are advised into transparent huge pages (a fresh megabyte costs 2.2 ms in 4 KiB pages,
// 1.2-1.6 ms in 2 MiB ones on these VMs: 1 800 -> 650 page faults, 144 -> 136 ms of CPU).
#pragma once

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <system_error>

#include "base/arena.h"

namespace df::cli {

inline constexpr std::size_t kHugeHeapBytes = 32u << 20;
// Songs longer than this (s) are long: their peak memory counts more than their start.
inline constexpr double kLongSongS = 600;

// What main() sets: arrays of 1 MiB and more mapped on their own.
inline void return_memory_when_freed() {
#ifdef __GLIBC__
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 * 1024);  // glibc's default
#endif
}

// Before decoding: a file of at most 16 MB (10 minutes of MP3 or Ogg at 200 kb/s; 90 s of CD
// WAV) is likely short; its decoding and the model's load reuse heap memory.
inline void reuse_memory_if_small(const std::filesystem::path& song) {
#ifdef __GLIBC__
  std::error_code ec;
  const std::uintmax_t bytes = std::filesystem::file_size(song, ec);
  if (ec || bytes > (16u << 20)) return;
  // (mallopt refuses thresholds it does not support, e.g. above 32 MiB before glibc 2.35: then
  // the heap stays as main() set it and nothing is advised.)
  if (mallopt(M_MMAP_THRESHOLD, 64 << 20) != 1) return;
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
  // The heap grown once by 32 MiB and that span advised into huge pages, then freed (the trim
  // threshold keeps it): the arrays later carved from it are faulted in 2 MiB at a time.
  if (void* p = std::malloc(kHugeHeapBytes)) {
    advise_huge_pages(p, kHugeHeapBytes);
    std::free(p);
  }
#else
  (void)song;
#endif
}

// After decoding, by the song's duration: longer than 10 minutes (a small file can hold an hour:
// 14 MB of MP3 at 32 kb/s, which with the heap peaked at 576 MB) returns to main()'s setting
// before the analysis, whose arrays are the large ones.
inline void settle_memory_policy(double duration_s) {
#ifdef __GLIBC__
  if (duration_s <= kLongSongS) return;
  return_memory_when_freed();
  malloc_trim(0);
#else
  (void)duration_s;
#endif
}

}  // namespace df::cli

// glibc's heap settings for the command line (docs/PERFORMANCE.md "A dance from a song" and
// "Long work"). A library does not change its host's allocator; the command does.
//
// Long songs: every array of 1 MiB and more is mapped and unmapped on its own (main() at start),
// so that a stage's arrays go back to the system when freed instead of glibc's adaptive
// threshold keeping them in the heap (a 1-hour song: peak RSS 520 -> 500 MB).
// Short songs: each such array is then fresh memory whose pages the kernel faults in and zeroes
// (4 400 page faults for the bundled 30 s example, about 5 us each on this project's VMs), so
// arrays of up to 64 MiB come from the heap and freed memory stays for the next stage.
#pragma once

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include <cstdint>
#include <filesystem>
#include <system_error>

namespace df::cli {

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
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
#else
  (void)song;
#endif
}

// After decoding, by the song's duration: longer than 10 minutes (a small file can hold an hour:
// 14 MB of MP3 at 32 kb/s, which with the heap peaked at 576 MB) returns to main()'s setting
// before the analysis, whose arrays are the large ones.
inline void settle_memory_policy(double duration_s) {
#ifdef __GLIBC__
  if (duration_s <= 600) return;
  return_memory_when_freed();
  malloc_trim(0);
#else
  (void)duration_s;
#endif
}

}  // namespace df::cli

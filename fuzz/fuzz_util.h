// Shared helpers of the libFuzzer targets (docs/HARDENING.md). Every target feeds the bytes to
// one parser of outside data; the parser may throw df::Error (the documented way to refuse an
// input) and nothing else: any other exception, a crash, a sanitizer report, a leak or a hang
// is a finding. Targets that return motion also check the result is a valid clip.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "motion/clip.h"

namespace df::fuzz {

// A private temporary folder for the targets that read files (removed at exit).
inline const std::filesystem::path& temp_dir() {
  static const std::filesystem::path dir = [] {
    std::string tmpl = (std::filesystem::temp_directory_path() / "df_fuzz_XXXXXX").string();
    if (!mkdtemp(tmpl.data())) {
      std::perror("mkdtemp");
      std::abort();
    }
    static std::filesystem::path keep = tmpl;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(keep, ec);
    });
    return std::filesystem::path(tmpl);
  }();
  return dir;
}

inline void write_bytes(const std::filesystem::path& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  f.close();
  if (!f) {
    std::fprintf(stderr, "cannot write %s\n", path.c_str());
    std::abort();
  }
}

// A parser that returned (did not throw) must have returned a valid motion.
inline void check_clip(const motion::MotionClip& clip, const char* what) {
  const std::string err = clip.validation_error();
  if (!err.empty()) {
    std::fprintf(stderr, "%s returned an invalid clip: %s\n", what, err.c_str());
    std::abort();
  }
}

}  // namespace df::fuzz

// BVH (src/io/bvh.cpp): parse_bvh on arbitrary text; a clip that parses must write back
// (bvh_text) to text that parses again.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "base/error.h"
#include "fuzz_util.h"
#include "io/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  df::motion::MotionClip clip;
  try {
    clip = df::io::parse_bvh(text, "fuzz.bvh");
  } catch (const df::Error&) {
    return 0;
  }
  df::fuzz::check_clip(clip, "parse_bvh");
  try {
    const auto again = df::io::parse_bvh(df::io::bvh_text(clip), "roundtrip.bvh");
    if (again.frames.size() != clip.frames.size()) {
      std::fprintf(stderr, "round trip changed the frame count\n");
      std::abort();
    }
  } catch (const df::Error& e) {
    std::fprintf(stderr, "our own BVH does not parse: %s\n", e.what());
    std::abort();
  }
  return 0;
}

// AIST++ pickle reader (src/io/aist.cpp): parse_aist on arbitrary bytes.
#include <cstdint>
#include <span>

#include "base/error.h"
#include "fuzz_util.h"
#include "io/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto clip = df::io::parse_aist(std::span<const std::uint8_t>(data, size), "fuzz.pkl");
    df::fuzz::check_clip(clip, "parse_aist");
  } catch (const df::Error&) {
  }
  return 0;
}

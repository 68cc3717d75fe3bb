// PhantomDance JSON (src/io/phantomdance.cpp): parse_phantomdance on arbitrary text.
#include <cstdint>
#include <string>

#include "base/error.h"
#include "fuzz_util.h"
#include "io/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto clip = df::io::parse_phantomdance(text, "fuzz.json");
    df::fuzz::check_clip(clip, "parse_phantomdance");
  } catch (const df::Error&) {
  }
  return 0;
}

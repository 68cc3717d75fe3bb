// The Dance with Melody reader (src/data/dwm.h): the input is config.json, a NUL byte, then
// skeletons.json (no NUL: all of it is skeletons.json and config.json is empty). Both are written
// into a pair folder with an empty audio.mp3; read_dwm_sequence, then retargeting and its
// evaluation run on what it accepts (what `danceformer convert --from dwm` and prepare do).
#include <cstdint>
#include <cstring>
#include <filesystem>

#include "base/error.h"
#include "data/dwm.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto dir = [] {
    const auto d = df::fuzz::temp_dir() / "DANCE_F_1";
    std::filesystem::create_directories(d);
    df::fuzz::write_bytes(d / "audio.mp3", nullptr, 0);
    return d;
  }();
  const void* nul = size ? std::memchr(data, 0, size) : nullptr;
  const std::size_t split = nul ? static_cast<std::size_t>(static_cast<const std::uint8_t*>(nul) - data) : 0;
  const std::size_t skel_begin = nul ? split + 1 : 0;
  df::fuzz::write_bytes(dir / "config.json", data, split);
  df::fuzz::write_bytes(dir / "skeletons.json", data + skel_begin, size - skel_begin);
  try {
    const df::data::DwmSequence seq = df::data::read_dwm_sequence(dir);
    const df::data::RetargetResult r = df::data::retarget_dwm(seq);
    df::fuzz::check_clip(r.clip, "retarget_dwm");
    (void)df::data::evaluate_retarget(seq, r);
  } catch (const df::Error&) {
  }
  return 0;
}

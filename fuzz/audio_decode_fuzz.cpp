// The audio decoding wrapper (src/audio/decode.cpp): load_audio on a temporary file holding
// the bytes (libsndfile reads WAV, FLAC, OGG/Vorbis, Opus, MP3 by content), with the CLI's
// defaults (22050 Hz, 3 h at most). A decoded result must be finite, as long as its duration
// says, and near [-1, 1] (the input is clamped before resampling; the resampler's ringing may
// overshoot a little, so the bound checked is 4).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "audio/audio.h"
#include "base/error.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto path = df::fuzz::temp_dir() / "input.audio";
  df::fuzz::write_bytes(path, data, size);
  try {
    const df::audio::Audio a = df::audio::load_audio(path);
    const double want = std::ceil(a.duration_s * a.sample_rate_hz);
    if (a.samples.empty() || std::abs(static_cast<double>(a.samples.size()) - want) > 1.0) {
      std::fprintf(stderr, "load_audio: %zu samples for %.6f s\n", a.samples.size(), a.duration_s);
      std::abort();
    }
    for (float s : a.samples) {
      if (!std::isfinite(s) || std::abs(s) > 4.0f) {
        std::fprintf(stderr, "load_audio: sample %g out of range\n", static_cast<double>(s));
        std::abort();
      }
    }
  } catch (const df::Error&) {
  }
  return 0;
}

// Tempo estimation and the Ellis (2007) dynamic-programming beat tracker as librosa 0.10.2
// implements it (DESIGN.md §3, SPECS.md §1.2-1.5).
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include "audio/audio.h"

namespace df::audio {

struct BeatOptions {
  std::optional<double> bpm;  // override the tempo estimate (the DP still places the beats)
};

struct BeatResult {
  double tempo_bpm = 0;
  std::vector<double> beat_times_s;  // strictly increasing
};

// Throws df::input_error naming audio.source when no beat can be found (silence, too short).
BeatResult track_beats(const Audio& audio, const BeatOptions& options = {});

// Reads beat times (seconds, the first number on each line; '#' comments and blank lines
// ignored). Throws df::input_error for a missing file, a bad number, or non-increasing times.
std::vector<double> read_beat_file(const std::filesystem::path& path);

}  // namespace df::audio

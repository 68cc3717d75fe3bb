// Dataset preparation: (motion, music) pairs -> training examples (docs/DESIGN.md §6), cached in one
// checksummed file (data/dataset.h) that is rebuilt only when an input changed.
//
//   df::data::PrepareOptions o;
//   o.format = df::data::SourceFormat::kDwm;
//   o.source_dir = "../shared/data/dance_with_melody";
//   o.output = "dwm.dfdata";
//   o.split_file = "data/splits/dwm_split.json";
//   df::data::PrepareSummary s = df::data::prepare_dataset(o);
//
// Accepted layouts (docs/DATA.md):
//   dwm           DIR/<pair>/{skeletons.json, config.json, audio.mp3}, one folder per pair.
//   phantomdance  motion DIR/**/<name>.json, music DIR/**/<name>.{wav,mp3,ogg,flac}.
//   aist          motion DIR/**/<seq>.pkl, music DIR/**/<name>.{wav,...} where <name> is the
//                 sequence name or its music id (the 5th "_" field, "mBR0").
//   bvh           motion DIR/**/<name>.bvh, music DIR/**/<name>.{wav,...}.
// A pair whose motion has no music file (or the reverse) is skipped with a warning.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "curves/fit.h"
#include "data/alignment.h"
#include "data/dataset.h"
#include "data/dwm.h"

namespace df::data {

enum class SourceFormat { kDwm, kPhantomDance, kAist, kBvh };

// "dwm", "phantomdance", "aist", "bvh"; throws usage_error naming the choices.
SourceFormat parse_source_format(std::string_view name);
std::string_view source_format_name(SourceFormat format);

struct PairSource {
  std::string name;
  std::filesystem::path motion;  // dwm: the pair folder
  std::filesystem::path audio;
  std::string style;             // dwm: from the folder name (DANCE_C_* chacha, _R_ rumba, ...)
};

// Finds the pairs under `dir` (sorted by name). Unpaired files are reported in `unpaired`
// ("<file>: no matching music file", ...). Throws input_error when `dir` is not a directory.
std::vector<PairSource> discover_pairs(SourceFormat format, const std::filesystem::path& dir,
                                       std::vector<std::string>* unpaired = nullptr);

// A split file: {"train": ["DANCE_C_2", ...], "val": [...]} (names as discover_pairs gives
// them; other keys allowed, e.g. "test"). Throws input_error naming the file for malformed
// JSON, a non-string name, or a name listed twice.
std::map<std::string, std::string> read_split_file(const std::filesystem::path& path);

struct PrepareOptions {
  SourceFormat format = SourceFormat::kDwm;
  std::filesystem::path source_dir;
  std::filesystem::path output;
  std::optional<std::filesystem::path> split_file;
  int num_threads = 2;             // pairs prepared in parallel (>= 1)
  bool force = false;              // rebuild even when the cache is up to date
  // Estimate the time scale / offset against the music beats (dwm: on by default; the other
  // formats keep their stated timing).
  std::optional<bool> align;
  AlignmentOptions alignment;
  curves::FitOptions fit;          // num_threads is set to 1 per pair internally
  RetargetOptions retarget;

  // Throws df::usage_error naming the first bad field and its allowed range (the nested
  // alignment, fit and retarget options included).
  void validate() const;
};

struct SkippedPair {
  std::string name;
  std::string reason;
};

struct PairReport {  // per kept pair, for the docs
  std::string name, style, split;
  int frames = 0, beats = 0;
  double tempo_bpm = 0, time_scale = 1, time_offset_s = 0, bc_before = 0, bc_after = 0;
  double retarget_angle_deg = 0, retarget_position_mm = 0, retarget_frame_scaled_mm = 0;
  double fit_rotation_mean_deg = 0, fit_fk_mean_mm = 0;
  double seconds = 0;  // wall time of this pair
};

struct PrepareSummary {
  int found = 0;             // pairs discovered (plus unpaired files)
  int kept = 0;              // pairs written
  bool rebuilt = false;      // false: the cache was up to date and left alone
  std::string cache_state;   // "missing", "up to date", "inputs changed", "corrupt: ...", "forced"
  std::vector<SkippedPair> skipped;
  std::vector<PairReport> pairs;
  double seconds = 0;
};

// Prepares every pair (in parallel), skipping bad pairs with a log warning naming the pair and
// the reason (missing file, motion shorter than two beats, no beats found, unreadable input),
// and writes the dataset atomically. When the output exists, is intact and its header matches
// the inputs (sizes, mtimes, split file hash, options), nothing is rebuilt. A corrupt output
// (checksum) is reported and rebuilt. Throws input_error when no pair could be kept, usage_error
// for bad options, output_error when the file cannot be written.
PrepareSummary prepare_dataset(const PrepareOptions& options);

// One pair -> one record (the worker of prepare_dataset). Throws df::Error for a bad pair.
PairRecord prepare_pair(const PairSource& source, const PrepareOptions& options,
                        PairReport* report = nullptr);

}  // namespace df::data

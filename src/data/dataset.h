// The prepared training set: one versioned, checksummed binary file that `danceformer prepare`
// writes and the trainer and evaluator read (docs/DESIGN.md §6; layout in docs/DATA.md). Torch-free.
//
//   df::data::Dataset ds = df::data::load_dataset("dwm.dfdata");
//   for (const auto& p : ds.pairs) if (p.split == "train") ...
//
// Times inside a record are "pair time": 0 is the motion's first frame; the song time of pair
// time t is motion_start_s + t.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "audio/features.h"
#include "curves/tcb.h"
#include "motion/clip.h"

namespace df::data {

inline constexpr char kDatasetMagic[8] = {'D', 'F', 'D', 'A', 'T', 'A', '\r', '\n'};
inline constexpr std::uint32_t kDatasetVersion = 1;

// One input file as the cache saw it (to decide whether a rebuild is needed).
struct InputStamp {
  std::string path;           // as found (absolute)
  std::uint64_t size_bytes = 0;
  std::int64_t mtime_ns = 0;  // last write time, nanoseconds since the file clock's epoch
  bool operator==(const InputStamp&) const = default;
};

struct DatasetHeader {
  std::uint32_t version = kDatasetVersion;
  std::string format;                 // "dwm", "phantomdance", "aist", "bvh"
  std::string source_dir;             // the folder prepared
  std::string options;                // the preparation settings that change the content
  std::string split_file;             // empty: no split given
  std::uint64_t split_hash = 0;       // FNV-1a 64 of the split file's bytes (0 without one)
  std::vector<InputStamp> inputs;     // every motion and audio file considered, sorted by path
  bool operator==(const DatasetHeader&) const = default;
};

struct PairRecord {
  std::string name;        // the pair's name (folder or file stem)
  std::string style;       // dwm: chacha, rumba, tango, waltz; others: ""
  std::string split;       // "train", "val", or "" (no split file / not listed)
  std::string motion_path, audio_path;
  // Time alignment (dwm; identity elsewhere): song_s = nominal_start + offset + scale * t_motion.
  double nominal_start_s = 0;  // the upstream reading of the motion's start in the song
  double time_scale = 1;
  double time_offset_s = 0;
  double motion_start_s = 0;   // song time of pair time 0 = nominal_start_s + time_offset_s
  double bc_before = 0, bc_after = 0;  // beat consistency before / after alignment
  double tempo_bpm = 0;
  // Beats inside the motion, pair time, >= 2, strictly increasing.
  std::vector<double> beat_times_s;
  std::vector<audio::StepFeatures> per_beat;     // one per beat (stage 1 input)
  std::vector<audio::StepFeatures> per_segment;  // one per segment (stage 2 input)
  std::vector<motion::Pose> key_poses;           // the motion at the beats
  // Fitted TCB parameters: per segment, the 99 curves (curves/tcb.h index order).
  std::vector<std::array<curves::TcbParams, curves::kNumCurves>> segments;
  motion::MotionClip motion;  // the dense motion, pair time (fps = source fps / time_scale)
  // Fit quality of the curves against the dense motion (curves::curves_error).
  double fit_rotation_mean_deg = 0, fit_fk_mean_mm = 0;
  // Retargeting quality (dwm only; 0 elsewhere).
  double retarget_angle_deg = 0, retarget_position_mm = 0;

  bool operator==(const PairRecord&) const;
};

struct Dataset {
  DatasetHeader header;
  std::vector<PairRecord> pairs;
};

// Writes atomically (write_file_atomic). Throws output_error.
void save_dataset(const std::filesystem::path& path, const Dataset& dataset);
// Throws df::input_error naming the file for: a missing file, a wrong magic ("not a danceformer
// dataset"), an unsupported version, a truncated file, or a checksum mismatch ("corrupt").
Dataset load_dataset(const std::filesystem::path& path);
// Reads only the header (checksum verified too). Same errors as load_dataset.
DatasetHeader load_dataset_header(const std::filesystem::path& path);

// FNV-1a 64 (ref: Fowler, Noll, Vo; IETF draft-eastlake-fnv).
std::uint64_t fnv1a64(const void* data, std::size_t size, std::uint64_t seed = 14695981039346656037ull);

}  // namespace df::data

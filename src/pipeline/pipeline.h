// The song-to-dance pipeline (docs/DESIGN.md §1, §7; docs/GENERATE.md) as a library stage: decoded
// audio + options -> a dance (beats, key times, key poses, curves, dense motion). `danceformer
// generate` (apps/cli/cmd_generate.cpp), the public API (include/danceformer/danceformer.h,
// src/api) and, through steps.h, `danceformer evaluate --data` run this same code; the command
// line only parses, reports and writes.
//
//   df::pipeline::Options o;                                       // seed, fps, bpm, cleanup, ...
//   df::pipeline::check_options(o);                                // usage_error, as the CLI words it
//   const auto model_path = df::pipeline::resolve_model("");      // bundled.h
//   df::pipeline::Loaded in = df::pipeline::load_model_and_song(   // the model beside the decoding
//       [&] { return std::make_shared<const df::model::Generator>(model_path); }, model_path, song, o);
//   const df::pipeline::Dance d = df::pipeline::make_dance(*in.gen, std::move(in.audio), o, in.side, song.string());
//   df::pipeline::write_output(d, "dance.glb");                    // export.h
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "audio/audio.h"
#include "cleanup/cleanup.h"
#include "curves/tcb.h"
#include "model/generator.h"
#include "motion/clip.h"
#include "pipeline/bundled.h"
#include "pipeline/steps.h"

namespace df::pipeline {

struct Options {
  std::uint64_t seed = 1;
  double fps = 60;                       // frame rate of the dense motion (what baked outputs hold)
  double bpm = 0;                        // > 0: this tempo instead of estimating it (--bpm)
  std::filesystem::path beats_file;      // --beats FILE: beat times, one per line, instead of tracking
  std::vector<double> beat_times;        // or the beat times themselves (the API); not with beats_file
  std::filesystem::path keyposes_file;   // --keyposes: an (edited) dance's .json
  bool cleanup = true;                   // false: --no-cleanup
  double max_key_bpm = 135;              // key poses on every k-th beat above this tempo (0: every beat)
  double energy_scale = 1;               // --energy: the key poses' calibrated key speed times this (energy.h)
  // --pulse: the beat pulse's depth on any key grid (curves/tcb.h BeatPulse; 0: none); < 0 (the
  // default): the model's, on a coarse grid only (model::EnergyCalibration::pulse_depth_for).
  double pulse_depth = -1;
};

// Throws usage_error, in the command line's words, for --fps or --bpm outside (0, 1000], a
// negative --max-key-bpm, --energy outside [0.25, 4], --pulse outside [0, 0.9], and options that
// exclude each other (--bpm / --beats / --keyposes; --energy / --pulse / --keyposes, whose key
// poses and pulse are the file's).
void check_options(const Options& o);

// Throws usage_error when the model cannot run these options (--keyposes and --energy need a
// two-stage model; `model_path` names it).
void check_model(const model::Generator& gen, const Options& o, const std::filesystem::path& model_path);

// What the options' files hold, read before the (slow) decoding so that a bad file fails fast.
struct SideInputs {
  std::optional<curves::RawCurves> edited;   // --keyposes
  std::string edited_source;
  std::optional<std::vector<double>> beats;  // --beats FILE or Options::beat_times
  std::string beats_source;
};
// Throws input_error: an unreadable or malformed file, fewer than two beat times, edited key
// poses whose root moves faster than a body can (20 m/s between two keys).
SideInputs read_side_inputs(const Options& o);

// The model, the options' side inputs and the decoded song, the model loading on a second thread
// while the song decodes (docs/PERFORMANCE.md "A dance from a song"). `load_model` returns the
// generator for `model_path` (the CLI loads it; the API keeps its last one); check_model runs on
// it. A model that fails stops the decoding at its next chunk and its error is the one thrown,
// so a missing or corrupt model fails before any slow work, as if it had loaded first; then the
// side inputs' and the song's errors, in that order. Seconds in model_s (the loader thread's)
// and decode_s.
struct Loaded {
  std::shared_ptr<const model::Generator> gen;
  SideInputs side;
  audio::Audio audio;
  double model_s = 0, decode_s = 0;
};
Loaded load_model_and_song(const std::function<std::shared_ptr<const model::Generator>()>& load_model,
                           const std::filesystem::path& model_path, const std::filesystem::path& song,
                           const Options& o);

// Seconds spent in each step of make_dance (the CLI's timing line).
struct Timings {
  double stft_s = 0, beats_s = 0, features_s = 0;  // features_s includes stft_s
  double stage1_s = 0, stage2_s = 0, curves_s = 0, cleanup_s = 0;
};

// A generated dance.
struct Dance {
  bool frames_model = false;             // the Curve-to-Frames baseline: no curves, 60 fps frames
  double song_duration_s = 0;
  std::vector<double> music_beats;       // the music's beats (tracked / given / the edited file's), before padding
  double tempo_bpm = 0;                  // the tracked tempo (0 when beats were given)
  int key_every = 1;                     // keys on every key_every-th music beat (key_grid)
  int added_keys = 0;                    // keys added to cover the song (cover_song)
  int kept_segments = -1;                // --keyposes: segments whose stored curves were kept
  EnergyGains energy;                    // the gains of the model's energy calibration (pipeline/energy.h)
  std::optional<curves::Curves> curves;  // two-stage: the exact curves
  motion::MotionClip frames60;           // Curve-to-Frames: the model's 60 fps frames (grounded)
  double fps = 60;
  bool cleanup = true;
  motion::MotionClip dense;              // at fps from 0 s: what every output holds (cleaned unless !cleanup)
  cleanup::CleanupReport report;         // when cleanup

  // The music's beats inside [0, song duration].
  std::vector<double> music_beats_inside() const;
  // The dance's pose at any time: the dense (cleaned) motion interpolated, or with no cleanup
  // the exact curves (what the outputs play).
  motion::Pose pose_at(double t) const;
  // The dance's end: its last key time (two-stage), the last frame's time (Curve-to-Frames).
  double end_s() const;
  // The key poses (two-stage), else the poses at the music's beats (the preview's strip).
  std::vector<motion::Pose> key_pose_strip() const;
};

// The whole generation after decoding: the frame analysis (one STFT for the onset envelope and
// the features), the beats and key times, the features, stage 1 and 2 (or the Curve-to-Frames
// model), the curves and the dense motion at o.fps, cleaned unless o.cleanup is false.
// `song` names the song in errors. Throws input_error (too few beats inside the song, edited
// beats past the song's end), model_error. Every step names itself to report_progress
// (base/progress.h), where an interrupt stops it.
Dance make_dance(const model::Generator& gen, const audio::Audio& audio, const Options& o, const SideInputs& in,
                 const std::string& song, Timings* timings = nullptr);
// The same dance from audio given away: its samples are freed once the beats are tracked and the
// frame analysis once the features are made, before the dense motion and the cleanup, the peak
// of a long song (`audio` is left with its duration and rate, no samples).
Dance make_dance(const model::Generator& gen, audio::Audio&& audio, const Options& o, const SideInputs& in,
                 const std::string& song, Timings* timings = nullptr);

// BC (paper Eq. 1; eval/motion_metrics.h) of the dance against the music's beats inside the
// song, at 60 fps: how well its kinematic beats (minima of the mean joint speed) fall on them.
struct BeatConsistency {
  double bc = 0;
  std::size_t beats = 0;
};
BeatConsistency beat_consistency(const Dance& d);

}  // namespace df::pipeline

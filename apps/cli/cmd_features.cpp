// danceformer features SONG -o FILE.json [--bpm X | --beats FILE]
// The music front end as a product: beats (tracked, at a given tempo, or read from a file) and
// the 53-d per-beat and per-segment feature vectors of docs/DESIGN.md §3, as JSON (written atomically).
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "audio/audio.h"
#include "audio/beats.h"
#include "audio/features.h"
#include "base/error.h"
#include "base/file.h"
#include "command.h"

namespace {

struct FeaturesOptions {
  std::string song;
  std::string output;
  double bpm = 0;
  std::string beats;
};

nlohmann::json vectors(const std::vector<df::audio::StepFeatures>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& s : v) a.push_back(std::vector<float>(s.begin(), s.end()));
  return a;
}

void run_features(const FeaturesOptions& o) {
  if (df::lower_extension(o.output) != "json") throw df::usage_error("-o must name a .json file, got '", o.output, "'");
  if (o.bpm != 0 && !(o.bpm > 0 && o.bpm <= 1000)) throw df::usage_error("--bpm must be in (0, 1000], got ", o.bpm);
  std::vector<double> given;
  if (!o.beats.empty()) {
    given = df::audio::read_beat_file(o.beats);
    if (given.size() < 2) throw df::input_error(o.beats, ": needs at least two beat times, got ", given.size());
  }
  const df::audio::Audio audio = df::audio::load_audio(o.song);
  df::audio::BeatOptions bo;
  if (o.bpm > 0) bo.bpm = o.bpm;
  const df::audio::AnalysisResult r = df::audio::analyze_music(audio, bo, o.beats.empty() ? nullptr : &given);
  nlohmann::json j;
  j["format"] = "danceformer-music-features";
  j["version"] = 1;
  j["source"] = o.song;
  j["duration_s"] = r.features.duration_s;
  j["sample_rate_hz"] = audio.sample_rate_hz;
  j["beats_from"] = !o.beats.empty() ? "file" : (o.bpm > 0 ? "tracker at the given tempo" : "tracker");
  j["tempo_bpm"] = r.beats.tempo_bpm;
  j["frame_feature_dim"] = df::audio::kFrameFeatureDim;
  j["step_feature_dim"] = df::audio::kStepFeatureDim;
  j["layout"] = {{"mfcc", {0, 13}}, {"mfcc_delta", {13, 26}}, {"mfcc_delta2", {26, 39}}, {"log_energy_db", {39, 40}},
                 {"chroma", {40, 52}}, {"interval_s", {52, 53}}};
  j["beat_window_s"] = df::audio::kBeatWindowS;
  j["beat_times_s"] = r.features.beat_times_s;
  j["per_beat"] = vectors(r.features.per_beat);
  j["per_segment"] = vectors(r.features.per_segment);
  df::write_file_atomic(o.output, j.dump() + "\n");
  std::fprintf(stderr, "tempo: %.2f BPM, %zu beats, %zu segments -> %s\n", r.beats.tempo_bpm,
               r.features.per_beat.size(), r.features.per_segment.size(), o.output.c_str());
}

void setup_features(CLI::App& app) {
  auto o = std::make_shared<FeaturesOptions>();
  CLI::App* cmd = app.add_subcommand("features", "Beats and the per-beat / per-segment music features of a song (JSON)");
  cmd->add_option("song", o->song, "Audio file (WAV, FLAC, OGG/Vorbis, Opus, MP3, M4A/AAC, or any other FFmpeg plays)")->required();
  cmd->add_option("-o,--output", o->output, "Output .json file")->required();
  auto* bpm = cmd->add_option("--bpm", o->bpm, "Use this tempo instead of estimating it");
  auto* beats = cmd->add_option("--beats", o->beats, "Use these beat times (one per line, seconds) instead of tracking");
  bpm->excludes(beats);
  beats->excludes(bpm);
  cmd->callback([o] { run_features(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("features", setup_features);

// danceformer evaluate: the paper's metrics and the AIST++ protocol's on motion files
// (docs/METRICS.md, DESIGN.md §9).
//
//   danceformer evaluate --generated DIR --reference DIR [--music DIR | --beats DIR]
//                        [--fps N] [--json OUT] [--name NAME] [corrected-form flags]
//
// Motions are paired by file stem (gen/song1.glb <-> ref/song1.bvh); music beats come from
// <stem>.<audio ext> in --music (beat tracking) or <stem>.txt in --beats, in seconds from the
// motion's first frame. Prints a table like the paper's Tables 2-4 (rows ground_truth and the
// generated set) with the fps and units, and writes it as JSON with --json.
//
// Extension point: the held-out-split mode (--data FILE --split val [--model] [--baselines])
// builds one df::eval::SystemClips per system (the model, Curve-to-Frames, ...) plus the
// reference clips, and hands them to report(), exactly as run_folders() does.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "audio/audio.h"
#include "audio/beats.h"
#include "base/error.h"
#include "base/file.h"
#include "base/log.h"
#include "command.h"
#include "eval/motion_metrics.h"
#include "io/motion_io.h"

namespace {

namespace fs = std::filesystem;

struct EvaluateOptions {
  std::string generated, reference, music, beats, json, name;
  double fps = 60;
  double bc_sigma_s = 0.05;
  double bc_smoothing_s = 0;
  bool npss_complex = false, kinetic_corrected = false, geometric_corrected = false;
  bool bas_seconds = false, foot_corrected = false;
};

const std::vector<std::string> kMotionExtensions = {"json", "bvh", "glb", "gltf", "pkl"};
const std::vector<std::string> kAudioExtensions = {"wav", "flac", "ogg", "mp3", "opus"};
const std::vector<std::string> kBeatExtensions = {"txt", "beats"};

bool has_extension(const fs::path& p, const std::vector<std::string>& exts) {
  const std::string e = df::lower_extension(p);
  return std::find(exts.begin(), exts.end(), e) != exts.end();
}

void require_dir(const std::string& dir, const char* option) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw df::input_error(dir, ": not a folder (", option, ")");
}

// stem -> file, for the files of `dir` whose extension is in `exts`; two files with one stem
// are an error (the pairing would be ambiguous).
std::map<std::string, fs::path> files_by_stem(const std::string& dir,
                                              const std::vector<std::string>& exts) {
  std::map<std::string, fs::path> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file(ec) || !has_extension(entry.path(), exts)) continue;
    const std::string stem = entry.path().stem().string();
    auto [it, inserted] = out.emplace(stem, entry.path());
    if (!inserted) {
      throw df::input_error(dir, ": two files with the stem '", stem, "' (",
                            it->second.filename().string(), ", ", entry.path().filename().string(),
                            "); keep one per stem");
    }
  }
  if (ec) throw df::input_error(dir, ": cannot list the folder: ", ec.message());
  return out;
}

std::vector<double> music_beats(const EvaluateOptions& o, const std::string& stem,
                                const std::map<std::string, fs::path>& beat_files) {
  if (o.music.empty() && o.beats.empty()) return {};
  auto it = beat_files.find(stem);
  if (it == beat_files.end()) {
    throw df::input_error(o.music.empty() ? o.beats : o.music, ": no ",
                          o.music.empty() ? "beat file" : "music file", " for '", stem, "'");
  }
  if (!o.beats.empty()) return df::audio::read_beat_file(it->second);
  return df::audio::track_beats(df::audio::load_audio(it->second)).beat_times_s;
}

df::eval::MetricsOptions metrics_options(const EvaluateOptions& o) {
  df::eval::MetricsOptions m;
  m.fps = o.fps;
  m.bc_sigma_s = o.bc_sigma_s;
  m.bc_speed_smoothing_s = o.bc_smoothing_s;
  m.npss_complex_power = o.npss_complex;
  m.kinetic_corrected = o.kinetic_corrected;
  m.geometric_corrected = o.geometric_corrected;
  m.bas_kernels_in_seconds = o.bas_seconds;
  m.foot_skating_corrected = o.foot_corrected;
  m.validate();
  return m;
}

// Every mode ends here: the table on stdout, the JSON file (atomically) with --json.
void report(const std::vector<df::eval::EvalClip>& reference,
            const std::vector<df::eval::SystemClips>& systems, const EvaluateOptions& o) {
  const df::eval::MetricsReport rep =
      df::eval::evaluate_systems(reference, systems, metrics_options(o));
  std::fputs(df::eval::format_metrics_table(rep).c_str(), stdout);
  if (!o.json.empty()) {
    df::eval::write_metrics_json(o.json, rep);
    df::log_info("wrote ", o.json);
  }
}

void run_folders(const EvaluateOptions& o) {
  require_dir(o.generated, "--generated");
  require_dir(o.reference, "--reference");
  if (!o.music.empty()) require_dir(o.music, "--music");
  if (!o.beats.empty()) require_dir(o.beats, "--beats");
  metrics_options(o);  // bad options fail before any file is read
  const auto gen_files = files_by_stem(o.generated, kMotionExtensions);
  const auto ref_files = files_by_stem(o.reference, kMotionExtensions);
  if (gen_files.empty()) {
    throw df::input_error(o.generated, ": no motion files (.json, .bvh, .glb, .gltf, .pkl)");
  }
  const auto beat_files = !o.beats.empty()   ? files_by_stem(o.beats, kBeatExtensions)
                          : !o.music.empty() ? files_by_stem(o.music, kAudioExtensions)
                                             : std::map<std::string, fs::path>{};
  if (o.music.empty() && o.beats.empty()) {
    df::log_warn("evaluate: no --music or --beats: BC and BAS are undefined ('-')");
  }
  df::eval::SystemClips system;
  system.name = o.name.empty() ? fs::path(o.generated).lexically_normal().filename().string() : o.name;
  if (system.name.empty() || system.name == "." || system.name == "..") system.name = "generated";
  std::vector<df::eval::EvalClip> reference;
  for (const auto& [stem, gen_path] : gen_files) {
    auto rit = ref_files.find(stem);
    if (rit == ref_files.end()) {
      throw df::input_error(gen_path.string(), ": no reference motion with the stem '", stem,
                            "' in ", o.reference);
    }
    const std::vector<double> beats = music_beats(o, stem, beat_files);
    system.clips.push_back({gen_path.string(), df::io::read_motion(gen_path), beats});
    reference.push_back({rit->second.string(), df::io::read_motion(rit->second), beats});
  }
  for (const auto& [stem, path] : ref_files) {
    if (!gen_files.count(stem)) {
      df::log_warn("evaluate: ", path.string(), " has no generated counterpart; not used");
    }
  }
  report(reference, {system}, o);
}

void run_evaluate(const EvaluateOptions& o) {
  if (o.generated.empty() || o.reference.empty()) {
    throw df::usage_error("evaluate needs --generated DIR and --reference DIR");
  }
  if (!o.music.empty() && !o.beats.empty()) {
    throw df::usage_error("evaluate: give --music or --beats, not both");
  }
  run_folders(o);
}

void setup_evaluate(CLI::App& app) {
  auto o = std::make_shared<EvaluateOptions>();
  auto* cmd = app.add_subcommand(
      "evaluate",
      "Score dances with the DanceFormer paper's metrics (NPSS, PFD, VFD, PVar, BC) and the "
      "AIST++ protocol's (FID_k, FID_g, Div_k, Div_g, BAS), plus foot skating and jerk "
      "(docs/METRICS.md)");
  cmd->add_option("--generated", o->generated,
                  "Folder of generated motions (.json .bvh .glb .gltf .pkl), paired with "
                  "--reference by file stem");
  cmd->add_option("--reference", o->reference, "Folder of ground-truth motions");
  cmd->add_option("--music", o->music,
                  "Folder of the music (<stem>.wav/.flac/.ogg/.mp3/.opus): beats are tracked; "
                  "the music starts with the motion's first frame");
  cmd->add_option("--beats", o->beats,
                  "Folder of beat files (<stem>.txt: one time in seconds per line, from the "
                  "motion's first frame)");
  cmd->add_option("--fps", o->fps, "Evaluation frame rate; every motion is resampled to it")
      ->check(CLI::Range(1.0, 1000.0))
      ->default_val(60);
  cmd->add_option("--json", o->json, "Also write the table as JSON to this file");
  cmd->add_option("--name", o->name, "Row name of the generated set (default: its folder's name)");
  cmd->add_option("--bc-sigma", o->bc_sigma_s, "BC Gaussian width in seconds")
      ->check(CLI::Range(1e-4, 10.0))
      ->default_val(0.05);
  cmd->add_option("--bc-smoothing", o->bc_smoothing_s,
                  "BC: Gaussian smoothing sigma (seconds) of the mean joint speed before its minima "
                  "are taken (default 0: none, as the paper)")
      ->check(CLI::Range(0.0, 10.0))
      ->default_val(0);
  cmd->add_flag("--npss-complex-power", o->npss_complex,
                "NPSS with |FFT|^2 (default: the official code's Re(FFT)^2)");
  cmd->add_flag("--kinetic-corrected", o->kinetic_corrected,
                "FID_k/Div_k with the corrected energy expenditure (default: the reference's bug)");
  cmd->add_flag("--geometric-corrected", o->geometric_corrected,
                "FID_g/Div_g with 1/fps per frame and move() on its 4th joint (default: the "
                "reference's 1/120 s and j3)");
  cmd->add_flag("--bas-seconds", o->bas_seconds,
                "BAS kernels in seconds (1/12 s, 0.05 s) instead of the reference's frames");
  cmd->add_flag("--foot-skating-corrected", o->foot_corrected,
                "Foot skating on the horizontal speed norm (default: LODGE's |mean(v_x, v_z)|)");
  cmd->callback([o] { run_evaluate(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("evaluate", setup_evaluate);

// danceformer evaluate: the paper's metrics and the AIST++ protocol's on motion files
// (docs/METRICS.md, docs/DESIGN.md §9).
//
//   danceformer evaluate --generated DIR --reference DIR [--music DIR | --beats DIR]
//                        [--fps N] [--json OUT] [--name NAME] [corrected-form flags]
//
// Motions are paired by file stem (gen/song1.glb <-> ref/song1.bvh); music beats come from
// <stem>.<audio ext> in --music (beat tracking) or <stem>.txt in --beats, in seconds from the
// motion's first frame. Prints a table like the paper's Tables 2-4 (rows ground_truth and the
// generated set), then the dance-quality and physical measures (eval/dance_measures.h), with the
// fps and units, and writes it as JSON with --json.
//
//   danceformer evaluate --data FILE [--split val] [--model FILE] [--baselines NAME=FILE,...]
//                        [--seed N] [--dump DIR] [--json OUT] [same metric flags]
//
// The held-out-split mode (evaluate_data.h): every model generates a dance
// for every pair of the split from its prepared music features (the same seed for all), and the
// table has the rows ground_truth, "danceformer" (--model, default the bundled model) and one per
// --baselines entry. --dump DIR also writes every evaluated clip (DIR/<row>/<pair>.json) and the
// beats (DIR/beats/<pair>.txt), so that the folder mode reproduces the table and peers' outputs
// can be scored on the same clips. Both modes end in report().
#include <algorithm>
#include <cstdio>
#include <cstdlib>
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
#include "bundled.h"
#include "command.h"
#include "eval/motion_metrics.h"
#include "io/motion_io.h"
#include "evaluate_data.h"

namespace {

namespace fs = std::filesystem;

struct EvaluateOptions {
  std::string generated, reference, music, beats, json, name;
  std::string data, split = "val", model, baselines, dump;
  std::uint64_t seed = 1;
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

using df::cli::resolve_model;

// "name=FILE,name=FILE" -> pairs, in order.
std::vector<std::pair<std::string, fs::path>> parse_baselines(const std::string& list) {
  std::vector<std::pair<std::string, fs::path>> out;
  size_t a = 0;
  while (a <= list.size() && !list.empty()) {
    const size_t b = std::min(list.find(',', a), list.size());
    const std::string item = list.substr(a, b - a);
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
      throw df::usage_error("--baselines: '", item, "' is not NAME=FILE (e.g. curve_to_frames=c2f.dfm)");
    out.emplace_back(item.substr(0, eq), item.substr(eq + 1));
    a = b + 1;
  }
  return out;
}

// --dump: every evaluated clip as DIR/<row>/<pair>.json, the beats as DIR/beats/<pair>.txt.
void dump_clips(const fs::path& dir, const std::vector<df::eval::EvalClip>& reference,
                const std::vector<df::eval::SystemClips>& systems) {
  auto write_set = [&](const std::string& row, const std::vector<df::eval::EvalClip>& clips) {
    fs::create_directories(dir / row);
    for (size_t i = 0; i < clips.size(); ++i) df::io::write_motion(dir / row / (reference[i].name + ".json"), clips[i].motion);
  };
  std::error_code ec;
  fs::create_directories(dir / "beats", ec);
  if (ec) throw df::output_error(dir.string(), ": cannot create the folder: ", ec.message());
  write_set("ground_truth", reference);
  for (const auto& s : systems) write_set(s.name, s.clips);
  for (const auto& r : reference) {
    std::string text;
    char b[64];
    for (double t : r.music_beats_s) {
      std::snprintf(b, sizeof b, "%.17g\n", t);
      text += b;
    }
    df::write_file_atomic(dir / "beats" / (r.name + ".txt"), text);
  }
  df::log_info("wrote the evaluated clips to ", dir.string());
}

void run_data(const EvaluateOptions& o) {
  if (!o.generated.empty() || !o.reference.empty() || !o.music.empty() || !o.beats.empty() || !o.name.empty())
    throw df::usage_error("evaluate: --data excludes --generated, --reference, --music, --beats and --name");
  metrics_options(o);  // bad options fail before any work
  df::cli::DataEvaluationInput in;
  in.data = o.data;
  in.split = o.split;
  in.seed = o.seed;
  in.models.emplace_back("danceformer", resolve_model(o.model));
  for (auto& b : parse_baselines(o.baselines)) in.models.push_back(std::move(b));
  const df::cli::DataEvaluation ev = df::cli::generate_for_split(in);
  if (!o.dump.empty()) dump_clips(o.dump, ev.reference, ev.systems);
  report(ev.reference, ev.systems, o);
}

void run_evaluate(const EvaluateOptions& o) {
  if (!o.data.empty()) return run_data(o);
  if (!o.model.empty() || !o.baselines.empty() || !o.dump.empty())
    throw df::usage_error("evaluate: --model, --baselines and --dump go with --data");
  if (o.generated.empty() || o.reference.empty()) {
    throw df::usage_error("evaluate needs --data FILE, or --generated DIR and --reference DIR");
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
      "AIST++ protocol's (FID_k, FID_g, Div_k, Div_g, BAS), plus foot skating and jerk, then "
      "dance-quality and physical measures as ../shared/tools/dance_check.py defines them "
      "(docs/METRICS.md)");
  cmd->add_option("--data", o->data,
                  "Prepared dataset (danceformer prepare --split): generate for every pair of --split "
                  "with --model and --baselines and score against its ground truth");
  cmd->add_option("--split", o->split, "With --data: the split to evaluate")->capture_default_str();
  cmd->add_option("--model", o->model,
                  "With --data: the model of the \"danceformer\" row (default: $DANCEFORMER_MODEL, else "
                  "models/danceformer-default.dfm)");
  cmd->add_option("--baselines", o->baselines,
                  "With --data: more rows, NAME=MODEL_FILE,... (e.g. curve_to_frames=c2f.dfm,kpm_linear=lin.dfm)");
  cmd->add_option("--seed", o->seed, "With --data: the seed of every generated dance")->capture_default_str();
  cmd->add_option("--dump", o->dump,
                  "With --data: also write the evaluated clips (DIR/<row>/<pair>.json) and beats "
                  "(DIR/beats/<pair>.txt)");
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

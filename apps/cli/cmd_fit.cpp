// danceformer fit MOTION (--music SONG | --beats FILE) -o OUT [--report FILE.json]
// danceformer fit DATASET.dfdata --pair NAME -o OUT [--report FILE.json]
// Fits the Kochanek-Bartels curves of a dense motion (docs/CURVES.md): key poses at the beats,
// 7 parameters per curve per segment. OUT: .json (curves, docs/CURVES.md) or .glb / .gltf
// (CUBICSPLINE keys at every knot: docs/CURVES.md §4 says where they are exact). The report holds the reconstruction errors
// (root position mm, joint rotation degrees, FK joint position mm, mean and max) and the time;
// with --baselines also those of linear interpolation and Catmull-Rom (t = c = b = 0) with the
// same key poses. A prepared training set (`danceformer prepare`, docs/DATA.md) gives a pair's
// dense motion (time-aligned) and its beats, so the labels the trainer uses can be refitted and
// scored (scripts/curves_report.sh). Bad input: a clear error, a non-zero exit code, and no
// output file.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "audio/audio.h"
#include "audio/beats.h"
#include "base/error.h"
#include "base/file.h"
#include "command.h"
#include "curves/fit.h"
#include "curves/tcb.h"
#include "data/dataset.h"
#include "data/dwm.h"
#include "io/curves_json.h"
#include "io/motion_io.h"

namespace {

struct FitCliOptions {
  std::string motion;
  std::string music;
  std::string beats;
  std::string output;
  std::string report;
  std::string pair;
  bool baselines = false;
  int threads = 0;
  int max_iterations = 40;
  double huber_k = 2;
  double offset_s = std::nan("");
  bool crop = false;
};

nlohmann::json error_json(const df::curves::ReconstructionError& e) {
  const auto& names = df::motion::smpl_skeleton().names;
  auto joint = [&](int j) { return j >= 0 ? std::string(names[j]) : std::string(); };
  return {{"frames", e.num_frames},
          {"root_position_mm", {{"mean", e.root_mean_mm}, {"max", e.root_max_mm}}},
          {"joint_rotation_deg",
           {{"mean", e.rotation_mean_deg},
            {"p99", e.rotation_p99_deg},
            {"max", e.rotation_max_deg},
            {"max_joint", joint(e.rotation_max_joint)},
            {"max_time_s", e.rotation_max_time_s}}},
          {"fk_joint_position_mm",
           {{"mean", e.fk_mean_mm},
            {"p95", e.fk_p95_mm},
            {"p99", e.fk_p99_mm},
            {"max", e.fk_max_mm},
            {"max_joint", joint(e.fk_max_joint)},
            {"max_time_s", e.fk_max_time_s}}}};
}

std::string ext_of(const std::string& path) { return df::lower_extension(path); }

// The motion and its key times, in motion time: a file read_motion reads, a Dance with Melody
// pair folder (retargeted), or a pair of a prepared training set (its dense motion, already in
// pair time); the beats given, tracked or the pair's, shifted by the offset and cropped.
struct FitInput {
  df::motion::MotionClip clip;
  std::vector<double> beats;
  std::string motion_source, beats_source;
  double offset_s = 0;
};

FitInput read_fit_input(const FitCliOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool dataset = ext_of(o.motion) == "dfdata";
  if (dataset == o.pair.empty()) {
    throw df::usage_error(dataset ? "fit: a .dfdata input needs --pair NAME"
                                  : "fit: --pair needs a prepared training set (.dfdata) input");
  }
  if (!dataset && o.music.empty() && o.beats.empty()) {
    throw df::usage_error("fit: give the key times with --music SONG or --beats FILE");
  }
  const bool dwm = !dataset && fs::is_directory(o.motion, ec);
  FitInput in;
  in.motion_source = o.motion;
  if (dataset) {
    df::data::Dataset ds = df::data::load_dataset(o.motion);
    const df::data::PairRecord* rec = nullptr;
    for (const auto& p : ds.pairs)
      if (p.name == o.pair) rec = &p;
    if (!rec) throw df::input_error(o.motion, ": no pair named ", o.pair);
    in.clip = rec->motion;
    in.beats = rec->beat_times_s;
    in.motion_source = o.motion + " pair " + o.pair;
    in.beats_source = in.motion_source + " (prepared beats)";
  } else {
    in.clip = dwm ? df::data::read_dwm_motion(o.motion) : df::io::read_motion(o.motion);
  }
  in.clip.validate(in.motion_source);

  // The beats, in song time; motion time = song time - offset.
  if (!o.beats.empty()) {
    in.beats = df::audio::read_beat_file(o.beats);
    in.beats_source = o.beats;
  } else if (!o.music.empty()) {
    in.beats = df::audio::track_beats(df::audio::load_audio(o.music)).beat_times_s;
    in.beats_source = o.music + " (tracked beats)";
  }
  in.offset_s = o.offset_s;
  if (std::isnan(in.offset_s)) {
    in.offset_s = dwm && (!o.beats.empty() || !o.music.empty())
                      ? df::data::read_dwm_sequence(o.motion).nominal_start_s()
                      : 0.0;
  }
  if (!std::isfinite(in.offset_s)) throw df::usage_error("--offset must be finite");
  for (double& t : in.beats) t -= in.offset_s;
  if (o.crop) {
    std::vector<double> kept;
    for (double t : in.beats)
      if (t >= 0 && t <= in.clip.duration_s()) kept.push_back(t);
    in.beats.swap(kept);
  }
  df::curves::check_fit_input(in.clip, in.beats, in.motion_source, in.beats_source);
  return in;
}

// --report: the input, the fit's statistics and errors (with --baselines, Catmull-Rom and linear).
nlohmann::json fit_report(const FitCliOptions& o, const FitInput& in, const df::curves::RawCurves& raw,
                          const df::curves::FitOptions& fo, const df::curves::FitStats& stats,
                          const df::curves::ReconstructionError& err) {
  nlohmann::json report;
  report["format"] = "danceformer.fit_report";
  report["version"] = 1;
  report["motion"] = in.motion_source;
  report["beats"] = in.beats_source;
  report["beat_offset_s"] = in.offset_s;
  report["motion_fps"] = in.clip.fps;
  report["motion_frames"] = in.clip.num_frames();
  report["num_beats"] = raw.num_keys();
  report["num_segments"] = raw.num_segments();
  report["span_s"] = {in.beats.front(), in.beats.back()};
  report["fit"] = {{"time_s", stats.time_s},
                   {"cpu_s", stats.cpu_s},
                   {"threads", o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency())},
                   {"max_iterations", o.max_iterations},
                   {"huber_k", o.huber_k},
                   {"mean_iterations", stats.mean_iterations},
                   {"initial_cost", stats.initial_cost},
                   {"final_cost", stats.final_cost}};
  report["errors"]["tcb"] = error_json(err);
  if (o.baselines) {
    df::curves::FitOptions cr = fo;
    cr.fit_tcb = false;
    df::curves::FitStats cr_stats;
    const df::curves::Curves cr_curves(df::curves::fit_curves(in.clip, in.beats, cr, &cr_stats));
    report["errors"]["catmull_rom"] = error_json(df::curves::curves_error(in.clip, cr_curves));
    report["errors"]["catmull_rom"]["time_s"] = cr_stats.time_s;
    report["errors"]["linear"] = error_json(df::curves::linear_error(in.clip, in.beats));
  }
  return report;
}

void run_fit(const FitCliOptions& o) {
  // Options first, before any work.
  const std::string ext = df::lower_extension(o.output);
  if (ext != "json" && ext != "glb" && ext != "gltf") {
    throw df::usage_error("-o ", o.output, ": the output must end in .json, .glb or .gltf");
  }
  if (o.report.empty() && o.baselines) throw df::usage_error("--baselines needs --report");
  if (o.threads < 0) throw df::usage_error("--threads must be >= 0");
  if (o.max_iterations < 1) throw df::usage_error("--max-iterations must be >= 1");

  const FitInput in = read_fit_input(o);
  df::curves::FitOptions fo;
  fo.num_threads = o.threads;
  fo.max_iterations = o.max_iterations;
  fo.huber_k = o.huber_k;
  df::curves::FitStats stats;
  const df::curves::RawCurves raw = df::curves::fit_curves(in.clip, in.beats, fo, &stats);
  const df::curves::Curves curves(raw);
  const df::curves::ReconstructionError err = df::curves::curves_error(in.clip, curves);
  const nlohmann::json report = o.report.empty() ? nlohmann::json() : fit_report(o, in, raw, fo, stats, err);

  // Outputs: the curves, then the report (each atomic).
  if (ext == "json") {
    df::io::write_curves_json(o.output, raw);
  } else {
    df::io::write_gltf(o.output, curves.to_keyframes());
  }
  if (!o.report.empty()) df::write_file_atomic(o.report, report.dump(2) + "\n");
  std::fprintf(stderr,
               "fit: %d beats, %d frames in %.2f s; FK joint position error %.2f mm mean, %.2f mm "
               "max; rotation %.3f deg mean; root %.2f mm mean\n",
               raw.num_keys(), err.num_frames, stats.time_s, err.fk_mean_mm, err.fk_max_mm,
               err.rotation_mean_deg, err.root_mean_mm);
}

void setup_fit(CLI::App& app) {
  auto o = std::make_shared<FitCliOptions>();
  CLI::App* cmd = app.add_subcommand(
      "fit", "Fit Kochanek-Bartels curves (7 parameters per curve per beat segment) to a motion");
  cmd->add_option("motion", o->motion,
                  "Motion file (.json, .bvh, .glb, .gltf, .pkl, PhantomDance .json) or a Dance "
                  "with Melody pair folder")
      ->required();
  auto* music = cmd->add_option("--music", o->music, "Song: its tracked beats are the key times");
  auto* beats = cmd->add_option("--beats", o->beats,
                                "Beat file (seconds, one per line): the key times");
  music->excludes(beats);
  beats->excludes(music);
  cmd->add_option("-o,--output", o->output,
                  "Output: .json (curves) or .glb / .gltf (CUBICSPLINE keys, exact)")
      ->required();
  cmd->add_option("--report", o->report,
                  "Write the reconstruction errors (mm, degrees) and the time here (JSON)");
  cmd->add_option("--pair", o->pair,
                  "With a prepared training set (.dfdata) as MOTION: the pair to fit (its dense "
                  "motion; its beats unless --music / --beats)");
  cmd->add_flag("--baselines", o->baselines,
                "With --report: also linear interpolation and Catmull-Rom (t = c = b = 0)");
  cmd->add_option("--threads", o->threads, "Fitting threads (0: all cores)");
  cmd->add_option("--max-iterations", o->max_iterations,
                  "Levenberg-Marquardt iterations per curve (default 40)");
  cmd->add_option("--huber", o->huber_k,
                  "Robust (Huber) loss at this many robust standard deviations of each curve's "
                  "start residuals; 0: least squares (default 2)")
      ->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--offset", o->offset_s,
                  "Seconds subtracted from the beat times to get motion times (default 0; for a "
                  "Dance with Melody folder its start position / 25)");
  cmd->add_flag("--crop", o->crop, "Drop beats outside the motion instead of failing");
  cmd->callback([o] {
    run_fit(*o);
  });
}

}  // namespace

DANCEFORMER_COMMAND("fit", setup_fit);

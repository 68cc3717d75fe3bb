// danceformer prepare --format dwm|phantomdance|aist|bvh DIR -o FILE [--split SPLITFILE]
// Turns (motion, music) pairs into the training set file (docs/DATA.md).
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "command.h"
#include "data/dwm.h"
#include "data/prepare.h"
#include "data/preview.h"

namespace {

struct PrepareArgs {
  std::string format;
  std::string dir;
  std::string output;
  std::string split;
  std::string report;
  std::string preview_dir;
  std::vector<int> preview_frames;
  int threads = 2;
  bool force = false;
  bool no_align = false;
  bool align = false;
  bool retarget_only = false;
  bool keep_floor = false;
};

nlohmann::json report_json(const df::data::PairReport& p) {
  return {{"name", p.name},
          {"style", p.style},
          {"split", p.split},
          {"frames", p.frames},
          {"beats", p.beats},
          {"tempo_bpm", p.tempo_bpm},
          {"time_scale", p.time_scale},
          {"time_offset_s", p.time_offset_s},
          {"bc_before", p.bc_before},
          {"bc_after", p.bc_after},
          {"retarget_angle_deg", p.retarget_angle_deg},
          {"retarget_position_mm", p.retarget_position_mm},
          {"retarget_frame_scaled_mm", p.retarget_frame_scaled_mm},
          {"fit_rotation_mean_deg", p.fit_rotation_mean_deg},
          {"fit_fk_mean_mm", p.fit_fk_mean_mm},
          {"seconds", p.seconds}};
}

std::vector<int> default_frames(int n) {
  return {n / 8, (3 * n) / 8, (5 * n) / 8, (7 * n) / 8};
}

// Retargeting only (dwm): quality per sequence and preview pictures, no music needed.
void run_retarget_only(const PrepareArgs& a) {
  using namespace df::data;
  const auto pairs = discover_pairs(SourceFormat::kDwm, a.dir);
  nlohmann::json rows = nlohmann::json::array();
  std::printf("%-12s %7s %9s %9s %9s %9s %11s\n", "pair", "frames", "angle_deg", "p95_deg", "pos_mm",
              "p95_mm", "frame_sc_mm");
  for (const auto& p : pairs) {
    DwmSequence seq;
    try {
      seq = read_dwm_sequence(p.motion);
    } catch (const df::Error& e) {
      std::fprintf(stderr, "warning: skipping pair %s: %s\n", p.name.c_str(), e.what());
      continue;
    }
    RetargetOptions ro;
    ro.floor_to_zero = !a.keep_floor;
    const RetargetResult r = retarget_dwm(seq, ro);
    const RetargetReport q = evaluate_retarget(seq, r);
    std::printf("%-12s %7d %9.2f %9.2f %9.1f %9.1f %11.1f\n", p.name.c_str(), q.frames,
                q.mean_bone_angle_deg, q.p95_bone_angle_deg, q.mean_position_error_mm,
                q.p95_position_error_mm, q.mean_position_error_frame_scaled_mm);
    nlohmann::json bones = nlohmann::json::object(), joints = nlohmann::json::object();
    for (size_t i = 0; i < q.bone_angle_deg.size(); ++i) bones[kBoneNames[i]] = q.bone_angle_deg[i];
    for (size_t i = 0; i < q.joint_error_mm.size(); ++i) joints[kJointNames[i]] = q.joint_error_mm[i];
    rows.push_back({{"name", p.name}, {"style", p.style}, {"frames", q.frames},
                    {"mean_bone_angle_deg", q.mean_bone_angle_deg},
                    {"p95_bone_angle_deg", q.p95_bone_angle_deg},
                    {"mean_position_error_mm", q.mean_position_error_mm},
                    {"p95_position_error_mm", q.p95_position_error_mm},
                    {"mean_position_error_frame_scaled_mm", q.mean_position_error_frame_scaled_mm},
                    {"floor_shift_m", r.floor_shift_m}, {"floor_drift_m", r.floor_drift_m},
                    {"residual_floor_drift_m", r.residual_floor_drift_m}, {"bone_angle_deg", bones},
                    {"joint_error_mm", joints}});
    if (!a.preview_dir.empty()) {
      std::filesystem::create_directories(a.preview_dir);
      const auto frames = a.preview_frames.empty() ? default_frames(q.frames) : a.preview_frames;
      write_retarget_preview(std::filesystem::path(a.preview_dir) / (p.name + ".png"), seq, r, frames);
    }
  }
  if (!a.report.empty()) df::write_file_atomic(a.report, rows.dump(1) + "\n");
}

void setup_prepare(CLI::App& app) {
  auto args = std::make_shared<PrepareArgs>();
  CLI::App* cmd = app.add_subcommand(
      "prepare",
      "Turn (motion, music) pairs into the training set file: beats, features, key poses, fitted "
      "curves, dense motion (docs/DATA.md)");
  cmd->add_option("--format", args->format, "Source layout: dwm, phantomdance, aist or bvh")
      ->required();
  cmd->add_option("dir", args->dir, "Folder holding the pairs")->required();
  cmd->add_option("-o,--output", args->output, "Dataset file to write (rebuilt only when an input changed)");
  cmd->add_option("--split", args->split, "Split file {\"train\": [names], \"val\": [names]}");
  cmd->add_option("--threads", args->threads, "Pairs prepared in parallel (default 2)");
  cmd->add_flag("--force", args->force, "Rebuild even when the file is up to date");
  cmd->add_flag("--no-align", args->no_align, "Keep the stated timing (default for all but dwm)");
  cmd->add_flag("--align", args->align, "Estimate time scale / offset against the beats (default for dwm)");
  cmd->add_option("--report", args->report, "Write a JSON report of every kept pair");
  cmd->add_flag("--retarget-only", args->retarget_only,
                "dwm: only retarget, print the per-sequence quality (no music, no dataset file)");
  cmd->add_option("--preview-dir", args->preview_dir,
                  "With --retarget-only: write <pair>.png pictures of observed vs retargeted frames");
  cmd->add_option("--preview-frames", args->preview_frames, "Frame indices for --preview-dir")
      ->delimiter(',');
  cmd->add_flag("--keep-floor", args->keep_floor,
                "dwm: keep the data's own height (floor near y = 5 cm) instead of moving the floor to y = 0");
  cmd->callback([args]() {
    using namespace df::data;
    PrepareOptions o;
    o.format = parse_source_format(args->format);
    o.source_dir = args->dir;
    if (args->retarget_only) {
      if (o.format != SourceFormat::kDwm) throw df::usage_error("--retarget-only needs --format dwm");
      return run_retarget_only(*args);
    }
    if (args->output.empty()) throw df::usage_error("prepare: -o FILE is required");
    if (args->align && args->no_align) throw df::usage_error("--align and --no-align exclude each other");
    o.output = args->output;
    if (!args->split.empty()) o.split_file = std::filesystem::path(args->split);
    o.num_threads = args->threads;
    o.force = args->force;
    if (args->align) o.align = true;
    if (args->no_align) o.align = false;
    o.retarget.floor_to_zero = !args->keep_floor;
    const PrepareSummary s = prepare_dataset(o);
    for (const auto& k : s.skipped) {
      std::printf("skipped %s: %s\n", k.name.c_str(), k.reason.c_str());
    }
    if (!s.rebuilt) {
      std::printf("%s is up to date: %d pairs (%.2f s)\n", args->output.c_str(), s.kept, s.seconds);
    } else {
      std::printf("kept %d of %d pairs -> %s (%s; %.1f s)\n", s.kept, s.found, args->output.c_str(),
                  s.cache_state.c_str(), s.seconds);
    }
    if (!args->report.empty() && s.rebuilt) {
      nlohmann::json rows = nlohmann::json::array();
      for (const auto& p : s.pairs) rows.push_back(report_json(p));
      nlohmann::json skipped = nlohmann::json::array();
      for (const auto& k : s.skipped) skipped.push_back({{"name", k.name}, {"reason", k.reason}});
      const nlohmann::json doc = {{"found", s.found}, {"kept", s.kept}, {"seconds", s.seconds},
                                  {"pairs", rows}, {"skipped", skipped}};
      df::write_file_atomic(args->report, doc.dump(1) + "\n");
    }
  });
}

}  // namespace

DANCEFORMER_COMMAND("prepare", setup_prepare);

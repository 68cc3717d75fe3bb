// danceformer generate [SONG] -o OUT [--model FILE] [--seed N] [--fps N] [--bpm X | --beats FILE]
//                      [--bake] [--preview FILE.mp4] [--also FILE ...] [--keyposes EDITED.json]
//                      [--no-cleanup] [--rig smpl|mixamo|unreal|unity]
// The main job (docs/DESIGN.md §1, §7; docs/GENERATE.md): decode, beats, features, stage 1 (a key
// pose per beat), stage 2 (TCB parameters per segment), curves, cleanup (docs/CLEANUP.md),
// export. The work is the pipeline's (src/pipeline, shared with the public API); this file
// parses the command line, checks the outputs, reports and writes. OUT's extension picks the
// format: .glb / .gltf (cleaned: LINEAR keys at every frame of --fps; --no-cleanup:
// CUBICSPLINE keys = the curves, exact or on a beat pulse within 0.2 mm, --bake: LINEAR keys at --fps),
// .bvh and .fbx (baked at --fps), .json (the curves JSON of io/curves_json.h: beats, key poses, curve
// parameters, readable back by --keyposes). Every output is computed and written into a hidden
// staging folder beside its target first; only when all of them succeeded are they renamed into
// place, so a failure leaves no partial output.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <exception>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "audio/audio.h"
#include "base/error.h"
#include "base/file.h"
#include "base/progress.h"
#include "command.h"
#include "memory_policy.h"
#include "model/config.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "motion/skeleton.h"
#include "pipeline/bundled.h"
#include "pipeline/export.h"
#include "pipeline/pipeline.h"
#include "render/render.h"

namespace fs = std::filesystem;

namespace {

struct GenerateOptions {
  std::string song;
  std::string output = "dance.glb";
  std::string model;
  std::uint64_t seed = 1;
  double fps = 60;
  double bpm = 0;
  std::string beats;
  bool bake = false;
  std::string preview;
  std::vector<std::string> also;
  std::string keyposes;
  bool no_cleanup = false;
  double max_key_bpm = 135;
  double energy = 1;
  double pulse = -1;  // -1: the model's (coarse grids)
  std::string rig = "smpl";  // joint names of the .glb/.gltf/.fbx/.bvh skeleton (motion::Rig)
  int preview_width = 640, preview_height = 480;
  double preview_fps = 30;
  // Test aid: write a random-initialised model file and exit.
  std::string make_model;
  std::string make_kind = "danceformer";
  std::string make_size = "tiny";
};

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

using df::pipeline::resolve_model;

// SONG, else the project's example song, samples/sectoid_metal_madness_excerpt.ogg (bundled.h).
inline constexpr const char* kExampleSong = "sectoid_metal_madness_excerpt.ogg";
fs::path resolve_song(const std::string& given) {
  if (!given.empty()) return given;
  const fs::path song = df::pipeline::find_bundled(fs::path("samples") / kExampleSong);
  if (!fs::exists(song))
    throw df::usage_error("no SONG given and the example song samples/", kExampleSong, " was not found");
  return song;
}

// The directory a path's file goes in must exist and be writable (checked before any work).
void check_writable_dir(const fs::path& p) {
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw df::output_error(p.string(), ": cannot write: folder '", dir.string(), "' does not exist");
  if (::access(dir.c_str(), W_OK) != 0)
    throw df::output_error(p.string(), ": cannot write: folder '", dir.string(), "' is not writable");
  if (fs::is_directory(p, ec)) throw df::output_error(p.string(), ": cannot write: it is a folder");
}

// Staging: every output is written into a hidden folder in its target's folder, then renamed.
class Staging {
 public:
  ~Staging() { discard(); }
  // Where to write `target` now.
  fs::path stage(const fs::path& target) {
    const fs::path dir = fs::absolute(target.has_parent_path() ? target.parent_path() : fs::path("."));
    auto it = dirs_.find(dir);
    if (it == dirs_.end()) {
      const fs::path s = dir / (".danceformer-stage-" + std::to_string(::getpid()) + "-" + std::to_string(dirs_.size()));
      std::error_code ec;
      fs::create_directory(s, ec);
      if (ec) throw df::output_error(target.string(), ": cannot write in '", dir.string(), "': ", ec.message());
      it = dirs_.emplace(dir, s).first;
    }
    return it->second / target.filename();
  }
  // Moves every staged file into place. Returns the final paths.
  std::vector<fs::path> commit() {
    std::vector<std::pair<fs::path, fs::path>> moves;
    for (const auto& [dir, s] : dirs_)
      for (const auto& e : fs::directory_iterator(s)) moves.emplace_back(e.path(), dir / e.path().filename());
    std::vector<fs::path> done;
    for (const auto& [from, to] : moves) {
      std::error_code ec;
      if (df::is_special_file(to)) {  // a device or FIFO: written into, not replaced (base/file.h)
        df::write_file_atomic(to, df::read_file_text(from));
        continue;
      }
      fs::rename(from, to, ec);
      if (ec) {
        for (const auto& d : done) fs::remove(d, ec);
        throw df::output_error(to.string(), ": cannot move the finished file into place: ", ec.message());
      }
      done.push_back(to);
    }
    discard();
    return done;
  }
  void discard() {
    for (const auto& [dir, s] : dirs_) {
      std::error_code ec;
      fs::remove_all(s, ec);
    }
    dirs_.clear();
  }

 private:
  std::map<fs::path, fs::path> dirs_;
};

// ", energy gain 1.30 (0.74-2.00)": the mean and range of the energy calibration's gains; empty
// without one.
std::string energy_note(const df::pipeline::EnergyGains& g) {
  if (g.min == 1 && g.max == 1) return "";
  char buf[80];
  std::snprintf(buf, sizeof buf, ", energy gain %.2f (%.2f-%.2f)", g.mean, g.min, g.max);
  return buf;
}

// ", beat pulse 0.19": the depth of the pulse the dance is played on (none: empty).
std::string pulse_note(const df::curves::BeatPulse& p) {
  if (!p.active()) return {};
  char buf[48];
  std::snprintf(buf, sizeof buf, ", beat pulse %.2f", p.depth);
  return buf;
}

void make_model(const GenerateOptions& o) {
  df::model::ModelConfig cfg = df::model::default_model_config(o.make_size);
  if (o.make_kind == "curve_to_frames") {
    cfg.kind = df::model::ModelKind::kCurveToFrames;
    cfg.stage1 = df::model::default_net_config(df::model::Task::kCurveToFrames, o.make_size);
  } else if (o.make_kind != "danceformer") {
    throw df::usage_error("--make-kind must be danceformer or curve_to_frames");
  }
  cfg.notes = "random initialisation (danceformer generate --make-model), untrained";
  df::model::write_model_file(o.make_model, df::model::random_model_file(cfg, false, o.seed));
  std::fprintf(stderr, "wrote untrained %s model (%s) to %s\n", o.make_kind.c_str(), o.make_size.c_str(),
               o.make_model.c_str());
}

// The pipeline's options from the command line's.
df::pipeline::Options pipeline_options(const GenerateOptions& o) {
  df::pipeline::Options p;
  p.seed = o.seed;
  p.fps = o.fps;
  p.bpm = o.bpm;
  p.beats_file = o.beats;
  p.keyposes_file = o.keyposes;
  p.cleanup = !o.no_cleanup;
  p.max_key_bpm = o.max_key_bpm;
  p.energy_scale = o.energy;
  p.pulse_depth = o.pulse;
  return p;
}

// Every file the command writes: -o, --also, and the preview with its key-pose strip.
struct OutputPlan {
  std::vector<fs::path> outputs;  // -o, --also..., [--preview, the strip]
  size_t dance_files = 0;         // the first dance_files of outputs are the dance's formats
  fs::path strip;                 // --preview's FILE.keyposes.png
  df::motion::Rig rig = df::motion::Rig::kSmpl;
};

// Checks the command line before any work: the options, the rig, every output's extension, no
// output named twice, every output's folder writable.
OutputPlan check_command_line(const GenerateOptions& o, const df::pipeline::Options& po) {
  if (o.output.empty()) throw df::usage_error("generate: -o OUT is required");
  df::pipeline::check_options(po);
  OutputPlan plan;
  plan.rig = df::motion::rig_from_string(o.rig);
  plan.outputs = {o.output};
  for (const auto& a : o.also) plan.outputs.push_back(a);
  plan.dance_files = plan.outputs.size();
  std::set<fs::path> seen;
  for (const auto& p : plan.outputs) {
    df::pipeline::out_kind(p);
    if (!seen.insert(fs::weakly_canonical(fs::absolute(p))).second)
      throw df::usage_error("output '", p.string(), "' is named twice");
  }
  if (!o.preview.empty()) {
    if (df::lower_extension(o.preview) != "mp4") throw df::usage_error("--preview must name an .mp4 file, got '", o.preview, "'");
    // ffmpeg before any work: without it nothing is written (not the .glb either).
    if (df::render::find_program("ffmpeg").empty())
      throw df::output_error(o.preview, ": --preview needs ffmpeg, which is not on the PATH (Debian: apt-get install "
                             "ffmpeg); nothing was written");
    plan.strip = fs::path(o.preview).replace_extension(".keyposes.png");
    plan.outputs.push_back(o.preview);
    plan.outputs.push_back(plan.strip);
  }
  for (const auto& p : plan.outputs) check_writable_dir(p);
  return plan;
}

// --preview: an MP4 of the figure with the song, and the strip of the key poses.
void write_preview(const df::pipeline::Dance& d, const GenerateOptions& o, const fs::path& song,
                   const OutputPlan& plan, Staging& staging) {
  df::render::VideoOptions vo;
  vo.fps = o.preview_fps;
  vo.duration_s = d.song_duration_s;
  vo.audio_path = song;
  df::render::RenderOptions ro;
  ro.width = o.preview_width;
  ro.height = o.preview_height;
  df::render::write_preview(staging.stage(o.preview), [&d](double t) { return d.pose_at(t); }, vo, ro);
  df::write_file_atomic(staging.stage(plan.strip),
                        df::render::encode_png_string(df::render::key_pose_strip(d.key_pose_strip())));
}

struct ReportTimes {
  double model = 0, decode = 0, bc = 0, write = 0, preview = 0, total = 0;
};

// The summary on stderr: the dance, the cleanup, BC, the timing of every step.
void report(const df::pipeline::Dance& d, const GenerateOptions& o, const fs::path& song, const fs::path& model_path,
            const df::pipeline::BeatConsistency& bc, const df::pipeline::Timings& t, const ReportTimes& rt) {
  if (d.frames_model) {
    std::fprintf(stderr, "generate: %s (%.2f s) with the Curve-to-Frames model %s: %d frames at 60 fps\n",
                 song.string().c_str(), d.song_duration_s, model_path.string().c_str(), d.frames60.num_frames());
  } else {
    const size_t n_keys = d.curves->raw().beat_times_s.size();
    const std::string edit_note =
        !o.keyposes.empty() ? "; key poses from " + o.keyposes + " (" + std::to_string(d.kept_segments) + " of " +
                                  std::to_string(n_keys - 1) + " segments' curves kept)"
                            : std::string();
    std::fprintf(stderr, "generate: %s (%.2f s%s) -> %zu key poses (%zu music beats%s, %d added to cover the song%s), model %s%s\n",
                 song.string().c_str(), d.song_duration_s,
                 d.tempo_bpm > 0 ? (", " + std::to_string(static_cast<int>(std::lround(d.tempo_bpm))) + " BPM").c_str() : "",
                 n_keys, d.music_beats.size(),
                 d.key_every > 1 ? (", a key on every " + std::to_string(d.key_every) + (d.key_every == 2 ? "nd" : "th") + " (--max-key-bpm)").c_str() : "",
                 d.added_keys, edit_note.c_str(), model_path.string().c_str(),
                 (energy_note(d.energy) + pulse_note(d.curves->raw().pulse)).c_str());
  }
  if (d.cleanup) {
    const df::cleanup::CleanupReport& r = d.report;
    std::fprintf(stderr,
                 "cleanup: %zu foot contacts locked, grounding offset %.3f .. %.3f m, %d jump(s) kept, knees "
                 "limited in %d frames, pelvis moved up to %.3f m (docs/CLEANUP.md)\n",
                 r.contacts.size(), r.ground_offset_min_m, r.ground_offset_max_m, r.jumps, r.knee_frames_limited,
                 r.max_pelvis_shift_m);
  }
  std::fprintf(stderr, "dance: BC %.3f against %zu music beats (paper Eq. 1, 60 fps; docs/METRICS.md)\n", bc.bc,
               bc.beats);
  std::fprintf(stderr,
               "timing: model %.3f s | decode %.3f s | beats %.3f s | features %.3f s | stage 1 %.3f s | "
               "stage 2 %.3f s | curves %.3f s | cleanup %.3f s | BC %.3f s | export %.3f s%s | total %.3f s\n",
               rt.model, rt.decode, t.beats_s, t.features_s, t.stage1_s, t.stage2_s, t.curves_s, t.cleanup_s, rt.bc,
               rt.write, o.preview.empty() ? "" : (" | preview " + std::to_string(rt.preview).substr(0, 5) + " s").c_str(),
               rt.total);
}

void run_generate(const GenerateOptions& o) {
  const auto t_start = Clock::now();
  if (!o.make_model.empty()) return make_model(o);
  const df::pipeline::Options po = pipeline_options(o);
  const OutputPlan plan = check_command_line(o, po);  // before any work: no output
  const fs::path song = resolve_song(o.song);
  ReportTimes rt;

  // The model loads beside the decoding (pipeline.h load_model_and_song).
  const fs::path model_path = resolve_model(o.model);
  df::cli::reuse_memory_if_small(song);
  df::pipeline::Loaded in = df::pipeline::load_model_and_song(
      [&] { return std::make_shared<const df::model::Generator>(model_path); }, model_path, song, po);
  rt.model = in.model_s;
  rt.decode = in.decode_s;
  const df::model::Generator& gen = *in.gen;
  df::cli::settle_memory_policy(in.audio.duration_s);
  if (in.audio.duration_s > df::cli::kLongSongS) gen.release_derived();  // the 1-hour song's peak
  df::audio::Audio audio = std::move(in.audio);
  const df::pipeline::SideInputs& side = in.side;

  df::pipeline::Timings timings;
  // The audio given away: its samples are freed as soon as the beats are tracked (pipeline.h).
  const df::pipeline::Dance dance = df::pipeline::make_dance(gen, std::move(audio), po, side, song.string(), &timings);

  auto t0 = Clock::now();
  const df::pipeline::BeatConsistency bc = df::pipeline::beat_consistency(dance);
  rt.bc = seconds_since(t0);

  df::report_progress("export", 0, 0);
  // Export into the staging folders, then rename everything into place.
  t0 = Clock::now();
  Staging staging;
  for (size_t i = 0; i < plan.dance_files; ++i)
    df::pipeline::write_output(dance, staging.stage(plan.outputs[i]), df::pipeline::ExportOptions{plan.rig, o.bake});
  rt.write = seconds_since(t0);
  if (!o.preview.empty()) {
    t0 = Clock::now();
    write_preview(dance, o, song, plan, staging);
    rt.preview = seconds_since(t0);
  }
  t0 = Clock::now();
  df::report_progress("export", 1, 1);  // clears the progress line; an interrupt stops here: nothing is moved into place
  const auto written = staging.commit();
  rt.write += seconds_since(t0);
  rt.total = seconds_since(t_start);

  report(dance, o, song, model_path, bc, timings, rt);
  for (const auto& w : written) std::printf("wrote %s\n", w.string().c_str());
}

void setup_generate(CLI::App& app) {
  auto o = std::make_shared<GenerateOptions>();
  auto* cmd = app.add_subcommand("generate",
                                 "Generate a dance for a song: beats, features, key poses (stage 1), curves "
                                 "(stage 2), export to .glb/.gltf/.fbx/.bvh/.json (docs/GENERATE.md)");
  cmd->add_option("song", o->song, "Audio file (WAV, FLAC, OGG/Vorbis, Opus, MP3, M4A/AAC, or any other FFmpeg plays; default: the example song samples/sectoid_metal_madness_excerpt.ogg)");
  cmd->add_option("-o,--output", o->output, "Output file: .glb, .gltf, .fbx, .bvh or .json (the format comes from the extension)")
      ->capture_default_str();
  cmd->add_option("--model", o->model,
                  "Model file (default: $DANCEFORMER_MODEL, else models/danceformer-default.dfm of the checkout)");
  cmd->add_option("--seed", o->seed, "Seed of the dance's noise: the same seed gives the same dance")->capture_default_str();
  cmd->add_option("--fps", o->fps, "Frame rate of baked outputs (.bvh, .fbx, --bake)")->capture_default_str();
  cmd->add_option("--bpm", o->bpm, "Use this tempo instead of estimating it");
  cmd->add_option("--beats", o->beats, "Use these beat times (one per line, seconds) instead of tracking");
  cmd->add_flag("--bake", o->bake, "glTF: LINEAR keys at --fps instead of the CUBICSPLINE curves");
  cmd->add_option("--preview", o->preview, "Also render an MP4 preview with the song (and FILE.keyposes.png)");
  cmd->add_option("--also", o->also, "One more output of the same dance (any of the formats); repeat for more")
      ->expected(1)
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--rig", o->rig,
                  "Joint names of the .glb/.gltf/.fbx/.bvh skeleton, for the retargeters of other tools: smpl "
                  "(Pelvis, L_Hip, ...), mixamo (mixamorig:Hips, ...), unreal (pelvis, thigh_l, ...) or unity "
                  "(Hips, LeftUpperLeg, ...); the same hierarchy and rest pose (docs/FORMATS.md)")
      ->capture_default_str();
  cmd->add_option("--max-key-bpm", o->max_key_bpm,
                  "Key poses on every k-th beat when the tempo is above this (dancers take fast songs at half time; 0: every beat)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  cmd->add_option("--energy", o->energy,
                  "Scale the dance's beat-to-beat motion: the key poses' calibrated key speed times this, in "
                  "[0.25, 4] (1: as the model was calibrated on its training dances; docs/GENERATE.md)")
      ->capture_default_str();
  cmd->add_option("--pulse", o->pulse,
                  "Slow the motion down on every music beat and speed it up between, along the same path, by "
                  "this depth in [0, 0.9] on any key grid (0: none; default: the model's, on a coarse key grid "
                  "only; docs/GENERATE.md)");
  cmd->add_flag("--no-cleanup", o->no_cleanup,
                "Write the model's raw motion: no knee limits, per-frame grounding or foot locking (docs/CLEANUP.md)");
  cmd->add_option("--keyposes", o->keyposes,
                  "Keep the beats, key poses and unedited segments' curves of this (edited) .json; stage 2 "
                  "refills the segments beside edited key poses");
  cmd->add_option("--preview-size", o->preview_width, "Preview width in pixels, even (height = 3/4 of it)")
      ->capture_default_str()
      ->each([o](const std::string&) { o->preview_height = (o->preview_width * 3 / 4) / 2 * 2; });
  cmd->add_option("--preview-fps", o->preview_fps, "Preview frame rate")->capture_default_str();
  cmd->add_option("--make-model", o->make_model, "Test aid: write a random-initialised model file and exit")->group("");
  cmd->add_option("--make-kind", o->make_kind, "Test aid: danceformer or curve_to_frames")->group("");
  cmd->add_option("--make-size", o->make_size, "Test aid: tiny, default, paper or micro")->group("");
  cmd->callback([o] { run_generate(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("generate", setup_generate);

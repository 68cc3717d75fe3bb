// danceformer generate [SONG] -o OUT [--model FILE] [--seed N] [--fps N] [--bpm X | --beats FILE]
//                      [--bake] [--preview FILE.mp4] [--also FILE ...] [--keyposes EDITED.json]
//                      [--no-cleanup] [--rig smpl|mixamo|unreal|unity]
// The main job (DESIGN.md §1, §7; docs/GENERATE.md): decode, beats, features, stage 1 (a key
// pose per beat), stage 2 (TCB parameters per segment), curves, cleanup (docs/CLEANUP.md),
// export. OUT's extension picks the format: .glb / .gltf (cleaned: LINEAR keys at every frame
// of --fps; --no-cleanup: CUBICSPLINE keys = the exact curves, --bake: LINEAR keys at --fps),
// .bvh and .fbx (baked at --fps), .json (the curves JSON of io/curves_json.h: beats, key poses, curve
// parameters, readable back by --keyposes). Every output is computed and written into a hidden
// staging folder beside its target first; only when all of them succeeded are they renamed into
// place, so a failure leaves no partial output.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "audio/audio.h"
#include "bundled.h"
#include "audio/beats.h"
#include "audio/features.h"
#include "base/error.h"
#include "base/file.h"
#include "base/progress.h"
#include "command.h"
#include "curves/tcb.h"
#include "eval/motion_metrics.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "model/config.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "motion/keyframes.h"
#include "motion/skeleton.h"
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

using df::cli::ground;
using df::cli::resolve_model;

// SONG, else the project's example song, samples/sectoid_metal_madness_excerpt.ogg (bundled.h).
inline constexpr const char* kExampleSong = "sectoid_metal_madness_excerpt.ogg";
fs::path resolve_song(const std::string& given) {
  if (!given.empty()) return given;
  const fs::path song = df::cli::find_bundled(fs::path("samples") / kExampleSong);
  if (!fs::exists(song))
    throw df::usage_error("no SONG given and the example song samples/", kExampleSong, " was not found");
  return song;
}

enum class OutKind { kGltf, kBvh, kFbx, kJson };
OutKind out_kind(const fs::path& p) {
  const std::string e = df::lower_extension(p);
  if (e == "glb" || e == "gltf") return OutKind::kGltf;
  if (e == "bvh") return OutKind::kBvh;
  if (e == "fbx") return OutKind::kFbx;
  if (e == "json") return OutKind::kJson;
  throw df::usage_error("output '", p.string(), "': unknown extension (use .glb, .gltf, .fbx, .bvh or .json)");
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

// The grid's step: the median interval of >= 2 beats (the upper one of an even count).
double beat_step_s(const std::vector<double>& beats) {
  std::vector<double> iv;
  for (size_t i = 1; i < beats.size(); ++i) iv.push_back(beats[i] - beats[i - 1]);
  std::nth_element(iv.begin(), iv.begin() + iv.size() / 2, iv.end());
  return iv[iv.size() / 2];
}

// The key grid: the music's beats, or every k-th of them when their tempo is above
// max_key_bpm (k the smallest with tempo / k <= max_key_bpm). The model learned from dances whose
// beat grids lie at 84-130 BPM (all but 4 of the 28 train pairs; docs/DATA.md), and it moves
// about as much per key as they do per beat, so a song tracked at 150-180 BPM would be danced at
// twice a dancer's speed; dancers take such songs at half time. 0 = every beat.
std::vector<double> key_grid(const std::vector<double>& beats, double max_key_bpm, int* every) {
  *every = 1;
  if (max_key_bpm <= 0 || beats.size() < 3) return beats;
  const double tempo = 60.0 / beat_step_s(beats);
  *every = std::max(1, static_cast<int>(std::ceil(tempo / max_key_bpm - 1e-9)));
  if (*every == 1) return beats;
  std::vector<double> out;
  for (size_t i = 0; i < beats.size(); i += static_cast<size_t>(*every)) out.push_back(beats[i]);
  return out.size() >= 2 ? out : beats;
}

// Extends the beat grid to the whole song so that the dance starts and ends with the music:
// beats continue backwards from the first beat (and forwards from the last) at the median beat
// interval while they stay at least half an interval inside the song, and a key is added at 0 s
// and at the end (the duration minus 1 ms) when no beat is within 1 ms of it. So no added key is
// closer than half an interval to its neighbour, except where the music's own first (last) beat
// is within half an interval of the song's start (end): that added key is then a "hold", its
// pose the neighbouring key's pose repeated and its segment without inner offsets, so the dance
// starts (ends) still instead of jumping from an unrelated pose (docs/GENERATE.md).
struct KeyTimes {
  std::vector<double> times;
  int added = 0;
  bool hold_first = false, hold_last = false;
};
KeyTimes cover_song(const std::vector<double>& beats, double duration_s) {
  const double step = beat_step_s(beats);
  const double end = std::max(beats.back(), duration_s - 1e-3);
  KeyTimes k;
  std::vector<double> front, back;
  for (double t = beats.front() - step; t >= 0.5 * step; t -= step) front.push_back(t);
  const double earliest = front.empty() ? beats.front() : front.back();
  if (earliest > 1e-3) {
    front.push_back(0.0);
    k.hold_first = earliest < 0.5 * step;
  }
  for (double t = beats.back() + step; t <= end - 0.5 * step; t += step) back.push_back(t);
  const double latest = back.empty() ? beats.back() : back.back();
  if (latest < end - 1e-3) {
    back.push_back(end);
    k.hold_last = end - latest < 0.5 * step;
  }
  k.times.assign(front.rbegin(), front.rend());
  k.times.insert(k.times.end(), beats.begin(), beats.end());
  k.times.insert(k.times.end(), back.begin(), back.end());
  k.added = static_cast<int>(front.size() + back.size());
  return k;
}

// Edited key poses whose root moves faster than any body can (kMaxRootSpeed, between two
// keys) are refused with the key named: no cleanup can make a dance of a pelvis that jumps 100 m
// between beats. Joint angles need no check: the cleanup limits the knees, and any rotation is a
// pose.
constexpr double kMaxRootSpeedMps = 20.0;  // a sprinter's top speed is about 12 m/s
void check_root_speed(const df::curves::RawCurves& raw, const std::string& source) {
  for (int k = 1; k < raw.num_keys(); ++k) {
    const double dt = raw.beat_times_s[k] - raw.beat_times_s[k - 1];
    const double d = df::motion::norm(raw.key_poses[k].root_translation_m - raw.key_poses[k - 1].root_translation_m);
    if (d > kMaxRootSpeedMps * dt)
      throw df::input_error(source, ": key pose ", k, " (", raw.beat_times_s[k], " s): the root moves ", d, " m in ",
                            dt, " s since the previous key, more than ", kMaxRootSpeedMps,
                            " m/s: not a motion a body can dance");
  }
}

std::vector<df::model::FrameFeatures> framewise_arrays(const df::audio::FrameFeatures& f) {
  std::vector<df::model::FrameFeatures> out(f.frames);
  for (size_t t = 0; t < f.frames; ++t) std::copy_n(f.frame(t), df::audio::kFrameFeatureDim, out[t].begin());
  return out;
}

void make_model(const GenerateOptions& o) {
  df::model::ModelConfig cfg = df::model::default_model_config(o.make_size);
  if (o.make_kind == "curve_to_frames") {
    cfg.kind = "curve_to_frames";
    cfg.stage1 = df::model::default_net_config(df::model::Task::kCurveToFrames, o.make_size);
  } else if (o.make_kind != "danceformer") {
    throw df::usage_error("--make-kind must be danceformer or curve_to_frames");
  }
  cfg.notes = "random initialisation (danceformer generate --make-model), untrained";
  df::model::write_model_file(o.make_model, df::model::random_model_file(cfg, false, o.seed));
  std::fprintf(stderr, "wrote untrained %s model (%s) to %s\n", o.make_kind.c_str(), o.make_size.c_str(),
               o.make_model.c_str());
}

void run_generate(const GenerateOptions& o) {
  const auto t_start = Clock::now();
  if (!o.make_model.empty()) return make_model(o);
  if (o.output.empty()) throw df::usage_error("generate: -o OUT is required");
  if (!(o.fps > 0 && o.fps <= 1000)) throw df::usage_error("--fps must be in (0, 1000], got ", o.fps);
  const df::motion::Rig rig = df::motion::rig_from_string(o.rig);  // before any work: no output
  if (o.bpm != 0 && !(o.bpm > 0 && o.bpm <= 1000)) throw df::usage_error("--bpm must be in (0, 1000], got ", o.bpm);
  if (o.bpm != 0 && !o.beats.empty()) throw df::usage_error("--bpm and --beats exclude each other");
  if (!o.keyposes.empty() && (o.bpm != 0 || !o.beats.empty()))
    throw df::usage_error("--keyposes brings its own beats: drop --bpm / --beats");
  std::vector<fs::path> outputs = {o.output};
  for (const auto& a : o.also) outputs.push_back(a);
  std::set<fs::path> seen;
  for (const auto& p : outputs) {
    out_kind(p);
    if (!seen.insert(fs::weakly_canonical(fs::absolute(p))).second)
      throw df::usage_error("output '", p.string(), "' is named twice");
  }
  fs::path strip_path;
  if (!o.preview.empty()) {
    if (df::lower_extension(o.preview) != "mp4") throw df::usage_error("--preview must name an .mp4 file, got '", o.preview, "'");
    // ffmpeg before any work: without it nothing is written (not the .glb either).
    if (df::render::find_program("ffmpeg").empty())
      throw df::output_error(o.preview, ": --preview needs ffmpeg, which is not on the PATH (Debian: apt-get install "
                             "ffmpeg); nothing was written");
    strip_path = fs::path(o.preview).replace_extension(".keyposes.png");
    outputs.push_back(o.preview);
    outputs.push_back(strip_path);
  }
  for (const auto& p : outputs) check_writable_dir(p);
  const fs::path song = resolve_song(o.song);

  // Model first: a missing or corrupt model fails before any slow work.
  auto t0 = Clock::now();
  const fs::path model_path = resolve_model(o.model);
  const df::model::Generator gen(model_path);
  const bool c2f = gen.config().kind == "curve_to_frames";
  if (c2f && !o.keyposes.empty()) throw df::usage_error("--keyposes needs a two-stage (danceformer) model, not ", model_path.string());
  const double t_model = seconds_since(t0);

  std::optional<df::curves::RawCurves> edited;
  if (!o.keyposes.empty()) {
    edited = df::io::read_curves_json(o.keyposes);
    check_root_speed(*edited, o.keyposes);
  }
  std::vector<double> file_beats;
  if (!o.beats.empty()) {
    file_beats = df::audio::read_beat_file(o.beats);
    if (file_beats.size() < 2) throw df::input_error(o.beats, ": needs at least two beat times, got ", file_beats.size());
  }

  t0 = Clock::now();
  df::audio::Audio audio = df::audio::load_audio(song);
  const double t_decode = seconds_since(t0);

  // One STFT analysis gives the onset envelope (beats) and the framewise features.
  t0 = Clock::now();
  const bool need_onset = !edited && o.beats.empty();
  df::audio::FrameAnalysis fa = df::audio::analyze_frames(audio, need_onset, true);
  const double t_stft = seconds_since(t0);

  t0 = Clock::now();
  std::vector<double> music_beats;  // the music's beats (BC reference), before padding
  std::vector<double> beats;        // the key times
  int padded = 0;
  int key_every = 1;  // keys on every key_every-th music beat (key_grid)
  bool hold_first = false, hold_last = false;
  double tempo = 0;
  if (edited) {
    beats = edited->beat_times_s;
    music_beats = beats;
  } else {
    if (!o.beats.empty()) {
      music_beats = file_beats;
    } else {
      df::audio::BeatOptions bo;
      if (o.bpm > 0) bo.bpm = o.bpm;
      const df::audio::BeatResult br = df::audio::beats_from_onset(audio, fa.onset_envelope, bo);
      music_beats = br.beat_times_s;
      tempo = br.tempo_bpm;
    }
    std::vector<double> inside;
    for (double b : music_beats)
      if (b >= 0 && b <= audio.duration_s) inside.push_back(b);
    if (inside.size() < 2)
      throw df::input_error(o.beats.empty() ? song.string() : o.beats, ": fewer than two beats inside the song (",
                            inside.size(), ")");
    KeyTimes kt = cover_song(key_grid(inside, o.max_key_bpm, &key_every), audio.duration_s);
    beats = std::move(kt.times);
    padded = kt.added;
    hold_first = kt.hold_first;
    hold_last = kt.hold_last;
  }
  const double t_beats = seconds_since(t0);

  t0 = Clock::now();
  df::audio::MusicFeatures feats;
  std::vector<df::model::FrameFeatures> c2f_in;
  if (c2f) {
    c2f_in = df::model::curve_to_frames_features(framewise_arrays(fa.features), fa.features.frame_rate_hz,
                                                 audio.duration_s, 60.0);
  } else {
    feats = df::audio::features_from_frames(fa.features, audio.duration_s, beats);
    if (feats.beat_times_s.size() != beats.size()) {
      if (edited)
        throw df::input_error(o.keyposes, ": ", beats.size() - feats.beat_times_s.size(),
                              " of its beats lie outside the song ", song.string(), " (",
                              audio.duration_s, " s)");
      // A beat dropped at an end: no hold there (the end key is gone or moved).
      if (feats.beat_times_s.empty() || feats.beat_times_s.front() != beats.front()) hold_first = false;
      if (feats.beat_times_s.empty() || feats.beat_times_s.back() != beats.back()) hold_last = false;
      beats = feats.beat_times_s;
    }
  }
  const double t_features = t_stft + seconds_since(t0);
  // The samples and the framewise features are not needed any more: their memory goes back
  // before the dense motion is made (a 1-hour song: 320 MB of samples).
  std::vector<float>().swap(audio.samples);
  fa = df::audio::FrameAnalysis{};

  df::report_progress("dance (stages 1 and 2)", 0, 0);  // the progress line: a stage name, no fraction
  // Stage 1, stage 2 (or the Curve-to-Frames baseline).
  double t_stage1 = 0, t_stage2 = 0, t_curves = 0;
  std::optional<df::curves::Curves> curves;
  df::motion::MotionClip c2f_clip;
  if (c2f) {
    t0 = Clock::now();
    c2f_clip.fps = 60;
    c2f_clip.frames = gen.generate_frames(c2f_in, o.seed);
    ground(c2f_clip.frames);
    c2f_clip.validate("Curve-to-Frames output");
    t_stage1 = seconds_since(t0);
  } else {
    t0 = Clock::now();
    std::vector<df::motion::Pose> keys;
    if (edited) {
      keys = edited->key_poses;
    } else {
      keys = gen.generate_key_poses(feats.per_beat, o.seed).poses;
      ground(keys);
      // Hold keys (cover_song): the neighbouring key pose repeated.
      if (keys.size() > 2 && hold_first) keys.front() = keys[1];
      if (keys.size() > 2 && hold_last) keys.back() = keys[keys.size() - 2];
    }
    t_stage1 = seconds_since(t0);
    t0 = Clock::now();
    auto params = gen.generate_curve_params(feats.per_segment, keys, o.seed);
    // A hold segment has no inner offsets (d1 = d2 = 0): it stays at the held pose.
    auto flatten = [](df::model::CurveParamVector& seg) {
      for (int c = 0; c < df::curves::kNumCurves; ++c) {
        seg[c * df::model::kParamsPerCurve + 4] = 0;
        seg[c * df::model::kParamsPerCurve + 6] = 0;
      }
    };
    if (keys.size() > 2 && hold_first && !params.empty()) flatten(params.front());
    if (keys.size() > 2 && hold_last && !params.empty()) flatten(params.back());
    t_stage2 = seconds_since(t0);
    t0 = Clock::now();
    // The edited keys of --keyposes are kept as given; a generated dance is grounded.
    df::curves::RawCurves raw = df::cli::raw_curves(beats, keys, params, "generated curves");
    if (edited)
      curves.emplace(raw);
    else
      curves.emplace(df::cli::grounded_curves(std::move(raw)));
    t_curves = seconds_since(t0);
  }

  df::report_progress("motion and cleanup", 0, 0);
  // The dense motion at --fps, what every output holds: the curves (or the Curve-to-Frames frames)
  // sampled and, unless --no-cleanup, cleaned (bundled.h dance_motion; docs/CLEANUP.md).
  t0 = Clock::now();
  const bool cleanup = !o.no_cleanup;
  df::cleanup::CleanupReport report;
  const df::motion::MotionClip baked =
      c2f ? df::cli::dance_motion(o.fps == 60 ? c2f_clip : c2f_clip.resampled(o.fps), cleanup, &report)
          : df::cli::dance_motion(*curves, o.fps, cleanup, &report);
  auto dense = [&]() -> const df::motion::MotionClip& { return baked; };
  auto pose_at = [&](double t) {
    return (cleanup || c2f) ? baked.sample(t) : curves->pose_at(t);
  };
  const double t_cleanup = seconds_since(t0);

  // BC (paper Eq. 1; eval/motion_metrics.h) of the dance against the music's beats, at 60 fps:
  // how well its kinematic beats (minima of the mean joint speed) fall on the music's beats.
  t0 = Clock::now();
  double bc = std::nan("");
  size_t bc_beats = 0;
  {
    std::vector<double> inside;
    for (double b : music_beats)
      if (b >= 0 && b <= audio.duration_s) inside.push_back(b);
    std::optional<df::motion::MotionClip> other60;  // when --fps is not 60
    const df::motion::MotionClip& at60 =
        o.fps == 60 ? dense()
                    : other60.emplace(c2f ? df::cli::dance_motion(c2f_clip, cleanup)
                                          : df::cli::dance_motion(*curves, 60, cleanup));
    const auto joints = df::eval::clip_joints(at60, 60, "generated dance", false);
    bc = df::eval::beat_consistency(df::eval::kinematic_beats_s(joints), inside, df::eval::MetricsOptions{}.bc_sigma_s,
                                    at60.duration_s());
    bc_beats = inside.size();
  }
  const double t_bc = seconds_since(t0);

  df::report_progress("export", 0, 0);
  // Export into the staging folders, then rename everything into place.
  t0 = Clock::now();
  Staging staging;
  for (size_t i = 0; i < 1 + o.also.size(); ++i) {
    const fs::path target = outputs[i];
    const fs::path staged = staging.stage(target);
    switch (out_kind(target)) {
      case OutKind::kGltf:
        // Exact for what is written: the curves' own CUBICSPLINE keys (--no-cleanup), or, for the
        // cleaned motion (a dense motion: the cleaned samples at --fps), LINEAR keys at every
        // frame, the same keys as --bake and the same frames as the .bvh (docs/CLEANUP.md).
        if (c2f || o.bake || cleanup)
          df::io::write_gltf(staged, dense(), df::io::GltfOptions{rig});
        else
          df::io::write_gltf(staged, curves->to_keyframes(), df::io::GltfOptions{rig});
        break;
      case OutKind::kBvh:
      case OutKind::kFbx: {  // LINEAR keys at every frame of --fps, the frames of the .bvh
        df::io::WriteOptions w;
        w.rig = rig;
        df::io::write_motion(staged, dense(), w);
        break;
      }
      case OutKind::kJson:
        if (c2f)
          df::io::write_motion(staged, dense());
        else
          df::io::write_curves_json(staged, curves->raw());
        break;
    }
  }
  const double t_export = seconds_since(t0);
  double t_preview = 0;
  if (!o.preview.empty()) {
    t0 = Clock::now();
    df::render::VideoOptions vo;
    vo.fps = o.preview_fps;
    vo.duration_s = audio.duration_s;
    vo.audio_path = song;
    df::render::RenderOptions ro;
    ro.width = o.preview_width;
    ro.height = o.preview_height;
    df::render::write_preview(staging.stage(o.preview), pose_at, vo, ro);
    std::vector<df::motion::Pose> strip_poses;
    if (c2f) {
      for (double b : music_beats)
        if (b >= 0 && b <= audio.duration_s) strip_poses.push_back(c2f_clip.sample(b));
    } else {
      strip_poses = curves->raw().key_poses;
    }
    if (strip_poses.empty()) strip_poses.push_back(pose_at(0));
    df::write_file_atomic(staging.stage(strip_path), df::render::encode_png_string(df::render::key_pose_strip(strip_poses)));
    t_preview = seconds_since(t0);
  }
  t0 = Clock::now();
  df::report_progress("export", 1, 1);  // clears the progress line; an interrupt stops here: nothing is moved into place
  const auto written = staging.commit();
  const double t_commit = seconds_since(t0);

  const size_t n_keys = c2f ? 0 : curves->raw().beat_times_s.size();
  const std::string edit_note = edited ? "; key poses from " + o.keyposes : std::string();
  if (c2f)
    std::fprintf(stderr, "generate: %s (%.2f s) with the Curve-to-Frames model %s: %d frames at 60 fps\n",
                 song.string().c_str(), audio.duration_s, model_path.string().c_str(), c2f_clip.num_frames());
  else
    std::fprintf(stderr, "generate: %s (%.2f s%s) -> %zu key poses (%zu music beats%s, %d added to cover the song%s), model %s\n",
                 song.string().c_str(), audio.duration_s,
                 tempo > 0 ? (", " + std::to_string(static_cast<int>(std::lround(tempo))) + " BPM").c_str() : "",
                 n_keys, music_beats.size(),
                 key_every > 1 ? (", a key on every " + std::to_string(key_every) + (key_every == 2 ? "nd" : "th") + " (--max-key-bpm)").c_str() : "",
                 padded, edit_note.c_str(), model_path.string().c_str());
  if (cleanup)
    std::fprintf(stderr,
                 "cleanup: %zu foot contacts locked, grounding offset %.3f .. %.3f m, %d jump(s) kept, knees "
                 "limited in %d frames, pelvis moved up to %.3f m (docs/CLEANUP.md)\n",
                 report.contacts.size(), report.ground_offset_min_m, report.ground_offset_max_m, report.jumps,
                 report.knee_frames_limited, report.max_pelvis_shift_m);
  std::fprintf(stderr, "dance: BC %.3f against %zu music beats (paper Eq. 1, 60 fps; docs/METRICS.md)\n", bc,
               bc_beats);
  std::fprintf(stderr,
               "timing: model %.3f s | decode %.3f s | beats %.3f s | features %.3f s | stage 1 %.3f s | "
               "stage 2 %.3f s | curves %.3f s | cleanup %.3f s | BC %.3f s | export %.3f s%s | total %.3f s\n",
               t_model, t_decode, t_beats, t_features, t_stage1, t_stage2, t_curves, t_cleanup, t_bc, t_export + t_commit,
               o.preview.empty() ? "" : (" | preview " + std::to_string(t_preview).substr(0, 5) + " s").c_str(),
               seconds_since(t_start));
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
  cmd->add_flag("--bake", o->bake, "glTF: LINEAR keys at --fps instead of the exact CUBICSPLINE curves");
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
  cmd->add_flag("--no-cleanup", o->no_cleanup,
                "Write the model's raw motion: no knee limits, per-frame grounding or foot locking (docs/CLEANUP.md)");
  cmd->add_option("--keyposes", o->keyposes,
                  "Keep the beats and key poses of this (edited) .json and let stage 2 refill the curves");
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

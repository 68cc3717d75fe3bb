#include "pipeline/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <atomic>
#include <exception>
#include <thread>

#include "audio/beats.h"
#include "audio/features.h"
#include "base/error.h"
#include "base/progress.h"
#include "eval/motion_metrics.h"
#include "io/curves_json.h"
#include "model/config.h"
#include "model/formats.h"
#include "motion/math.h"
#include "pipeline/key_times.h"

namespace df::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

bool is_frames_model(const model::Generator& gen) { return gen.config().kind == model::ModelKind::kCurveToFrames; }

// Edited key poses whose root moves faster than any body can (kMaxRootSpeed, between two
// keys) are refused with the key named: no cleanup can make a dance of a pelvis that jumps 100 m
// between beats. Joint angles need no check: the cleanup limits the knees, and any rotation is a
// pose.
constexpr double kMaxRootSpeedMps = 20.0;  // a sprinter's top speed is about 12 m/s
void check_root_speed(const curves::RawCurves& raw, const std::string& source) {
  for (int k = 1; k < raw.num_keys(); ++k) {
    const double dt = raw.beat_times_s[k] - raw.beat_times_s[k - 1];
    const double d = motion::norm(raw.key_poses[k].root_translation_m - raw.key_poses[k - 1].root_translation_m);
    if (d > kMaxRootSpeedMps * dt)
      throw input_error(source, ": key pose ", k, " (", raw.beat_times_s[k], " s): the root moves ", d, " m in ", dt,
                        " s since the previous key, more than ", kMaxRootSpeedMps, " m/s: not a motion a body can dance");
  }
}

// Edited key times may end after the song by at most this (decoders differ by a few ms of
// padding; generate's last key is 1 ms before the song's end).
constexpr double kEditedEndSlackS = 0.05;

std::vector<model::FrameFeatures> framewise_arrays(const audio::FrameFeatures& f) {
  std::vector<model::FrameFeatures> out(f.frames);
  for (size_t t = 0; t < f.frames; ++t) std::copy_n(f.frame(t), audio::kFrameFeatureDim, out[t].begin());
  return out;
}

std::vector<double> inside_song(const std::vector<double>& beats, double duration_s) {
  std::vector<double> inside;
  for (double b : beats)
    if (b >= 0 && b <= duration_s) inside.push_back(b);
  return inside;
}

// The key times and what the music's beats were: the edited file's beats, or the tracked (given)
// beats thinned (key_grid) and extended over the song (cover_song).
struct BeatPlan {
  std::vector<double> music_beats, keys;
  double tempo = 0;
  int every = 1, added = 0;
  Holds holds;
};
BeatPlan plan_beats(const audio::Audio& audio, const audio::FrameAnalysis& fa, const Options& o,
                    const SideInputs& in, const std::string& song) {
  BeatPlan p;
  if (in.edited) {
    p.keys = in.edited->beat_times_s;
    // The music's beats: the file's pulse beats when it has a pulse (a coarse grid), else its keys.
    p.music_beats = in.edited->pulse.active() ? in.edited->pulse.beat_times_s : p.keys;
    if (p.keys.back() > audio.duration_s + kEditedEndSlackS)
      throw input_error(in.edited_source, ": its key poses run to ", p.keys.back(), " s, past the end of the song ",
                        song, " (", audio.duration_s,
                        " s): they were made for a longer song (generate a dance for this song, or cut the key "
                        "poses after its end)");
    return p;
  }
  if (in.beats) {
    p.music_beats = *in.beats;
  } else {
    audio::BeatOptions bo;
    if (o.bpm > 0) bo.bpm = o.bpm;
    const audio::BeatResult br = audio::beats_from_onset(audio, fa.onset_envelope, bo);
    p.music_beats = br.beat_times_s;
    p.tempo = br.tempo_bpm;
  }
  const std::vector<double> inside = inside_song(p.music_beats, audio.duration_s);
  if (inside.size() < 2)
    throw input_error(in.beats ? in.beats_source : song, ": fewer than two beats inside the song (", inside.size(), ")");
  KeyTimes kt = cover_song(key_grid(inside, o.max_key_bpm, &p.every), audio.duration_s);
  p.keys = std::move(kt.times);
  p.added = kt.added;
  p.holds = {kt.hold_first, kt.hold_last};
  return p;
}

// The dense motion at o.fps, what every output holds: the curves (or the Curve-to-Frames frames)
// sampled and, unless --no-cleanup, cleaned (steps.h dance_motion; docs/CLEANUP.md).
void make_dense(Dance& d) {
  d.dense = d.frames_model ? dance_motion(d.fps == 60 ? d.frames60 : d.frames60.resampled(d.fps), d.cleanup, &d.report)
                           : dance_motion(*d.curves, d.fps, d.cleanup, &d.report);
}

}  // namespace

void check_options(const Options& o) {
  if (!(o.fps > 0 && o.fps <= 1000)) throw usage_error("--fps must be in (0, 1000], got ", o.fps);
  if (o.bpm != 0 && !(o.bpm > 0 && o.bpm <= 1000)) throw usage_error("--bpm must be in (0, 1000], got ", o.bpm);
  if (!(o.max_key_bpm >= 0 && o.max_key_bpm <= 1000))
    throw usage_error("--max-key-bpm must be in [0, 1000], got ", o.max_key_bpm);
  const bool beats = !o.beats_file.empty() || !o.beat_times.empty();
  if (!o.beats_file.empty() && !o.beat_times.empty())
    throw usage_error("--beats: give a beats file or the beat times, not both");
  if (o.bpm != 0 && beats) throw usage_error("--bpm and --beats exclude each other");
  if (!o.keyposes_file.empty() && (o.bpm != 0 || beats))
    throw usage_error("--keyposes brings its own beats: drop --bpm / --beats");
  if (!(o.energy_scale >= kMinEnergyScale && o.energy_scale <= kMaxEnergyScale))
    throw usage_error("--energy must be in [", kMinEnergyScale, ", ", kMaxEnergyScale, "], got ", o.energy_scale);
  if (!o.keyposes_file.empty() && o.energy_scale != 1)
    throw usage_error("--energy scales the generated key poses; --keyposes keeps the file's: drop one");
  if (!(o.pulse_depth < 0) && !(o.pulse_depth >= 0 && o.pulse_depth <= curves::kMaxPulseDepth))
    throw usage_error("--pulse must be in [0, ", curves::kMaxPulseDepth, "], got ", o.pulse_depth);
  if (!o.keyposes_file.empty() && !(o.pulse_depth < 0))
    throw usage_error("--pulse sets the generated dance's beat pulse; --keyposes keeps the file's: drop one");
}

void check_model(const model::Generator& gen, const Options& o, const std::filesystem::path& model_path) {
  if (is_frames_model(gen) && !o.keyposes_file.empty())
    throw usage_error("--keyposes needs a two-stage (danceformer) model, not ", model_path.string());
  if (is_frames_model(gen) && o.energy_scale != 1)
    throw usage_error("--energy scales key poses: it needs a two-stage (danceformer) model, not ", model_path.string());
  if (is_frames_model(gen) && !(o.pulse_depth < 0))
    throw usage_error("--pulse plays curves on the beat: it needs a two-stage (danceformer) model, not ",
                      model_path.string());
}

SideInputs read_side_inputs(const Options& o) {
  SideInputs in;
  if (!o.keyposes_file.empty()) {
    in.edited_source = o.keyposes_file.string();
    in.edited = io::read_curves_json(o.keyposes_file);
    check_root_speed(*in.edited, in.edited_source);
  }
  if (!o.beats_file.empty()) {
    in.beats_source = o.beats_file.string();
    in.beats = audio::read_beat_file(o.beats_file);
  } else if (!o.beat_times.empty()) {
    in.beats_source = "beat_times";
    in.beats = o.beat_times;
  }
  if (in.beats && in.beats->size() < 2)
    throw input_error(in.beats_source, ": needs at least two beat times, got ", in.beats->size());
  return in;
}

namespace {

// make_dance's body. `owned`, when given, is `audio` itself, which the caller gave away: its
// samples are freed once the beats are tracked, and the frame analysis once the features are
// made, so that the dense motion and the cleanup (the peak of a long song) do not hold them
// (a 1-hour song at 22 050 Hz: 318 MB of samples; docs/PERFORMANCE.md "Long work").
Dance make_dance_from(const model::Generator& gen, const audio::Audio& audio, audio::Audio* owned, const Options& o,
                      const SideInputs& in, const std::string& song, Timings& t) {
  Dance d;
  d.frames_model = is_frames_model(gen);
  d.song_duration_s = audio.duration_s;
  d.fps = o.fps;
  d.cleanup = o.cleanup;

  // One STFT analysis gives the onset envelope (beats) and the framewise features.
  auto t0 = Clock::now();
  const bool need_onset = !in.edited && !in.beats;
  audio::FrameAnalysis fa = audio::analyze_frames(audio, need_onset, true);
  t.stft_s = seconds_since(t0);

  t0 = Clock::now();
  report_progress("beats", 0, 0);
  BeatPlan plan = plan_beats(audio, fa, o, in, song);
  d.music_beats = plan.music_beats;
  d.tempo_bpm = plan.tempo;
  d.key_every = plan.every;
  d.added_keys = plan.added;
  t.beats_s = seconds_since(t0);
  if (owned) std::vector<float>().swap(owned->samples);
  std::vector<float>().swap(fa.onset_envelope);

  // Features, then stage 1 and 2 (or the Curve-to-Frames baseline).
  t0 = Clock::now();
  report_progress("features", 0, 0);
  StageTimes st;
  if (d.frames_model) {
    const auto per_frame = model::curve_to_frames_features(framewise_arrays(fa.features), fa.features.frame_rate_hz,
                                                           audio.duration_s, 60.0);
    fa = audio::FrameAnalysis{};
    t.features_s = t.stft_s + seconds_since(t0);
    t0 = Clock::now();
    report_progress("dance (Curve-to-Frames)", 0, 0);
    d.frames60 = frames_dance(gen, per_frame, o.seed);
    d.frames60.validate("Curve-to-Frames output");
    st.stage1_s = seconds_since(t0);
  } else {
    audio::MusicFeatures feats = audio::features_from_frames(fa.features, audio.duration_s, plan.keys);
    fa = audio::FrameAnalysis{};
    t.features_s = t.stft_s + seconds_since(t0);
    report_progress(in.edited ? "dance (stage 2)" : "dance (stages 1 and 2)", 0, 0);
    if (in.edited)
      d.curves.emplace(refill_curves(gen, *in.edited, feats.per_segment, o.seed, &d.kept_segments, &st));
    else
      d.curves.emplace(two_stage_curves(gen, plan.keys, feats.per_beat, feats.per_segment, o.seed, plan.holds,
                                        "generated curves", &st, &d.energy, o.energy_scale, plan.every,
                                        inside_song(plan.music_beats, audio.duration_s), o.pulse_depth));
  }
  t.stage1_s = st.stage1_s;
  t.stage2_s = st.stage2_s;
  t.curves_s = st.curves_s;

  t0 = Clock::now();
  report_progress(d.cleanup ? "motion and cleanup" : "motion", 0, 0);
  make_dense(d);
  t.cleanup_s = seconds_since(t0);
  return d;
}

}  // namespace

Dance make_dance(const model::Generator& gen, const audio::Audio& audio, const Options& o, const SideInputs& in,
                 const std::string& song, Timings* timings) {
  Timings local;
  return make_dance_from(gen, audio, nullptr, o, in, song, timings ? *timings : local);
}

Dance make_dance(const model::Generator& gen, audio::Audio&& audio, const Options& o, const SideInputs& in,
                 const std::string& song, Timings* timings) {
  Timings local;
  return make_dance_from(gen, audio, &audio, o, in, song, timings ? *timings : local);
}

std::vector<double> Dance::music_beats_inside() const { return inside_song(music_beats, song_duration_s); }

motion::Pose Dance::pose_at(double t) const {
  return (cleanup || frames_model) ? dense.sample(t) : curves->pose_at(t);
}

double Dance::end_s() const { return curves ? curves->end_s() : dense.duration_s(); }

std::vector<motion::Pose> Dance::key_pose_strip() const {
  std::vector<motion::Pose> poses;
  if (frames_model) {
    for (double b : music_beats_inside()) poses.push_back(frames60.sample(b));
  } else {
    poses = curves->raw().key_poses;
  }
  if (poses.empty()) poses.push_back(pose_at(0));
  return poses;
}

BeatConsistency beat_consistency(const Dance& d) {
  report_progress("beat consistency", 0, 0);
  const std::vector<double> inside = d.music_beats_inside();
  std::optional<motion::MotionClip> other60;  // when the dance's fps is not 60
  const motion::MotionClip& at60 =
      d.fps == 60 ? d.dense
                  : other60.emplace(d.frames_model ? dance_motion(d.frames60, d.cleanup) : dance_motion(*d.curves, 60, d.cleanup));
  // Positions only: the kinematic beats need no rotations (a 1-hour dance: 124 MB less).
  const auto joints = eval::clip_joints(at60, 60, "generated dance", false);
  BeatConsistency r;
  r.bc = eval::beat_consistency(eval::kinematic_beats_s(joints), inside, eval::MetricsOptions{}.bc_sigma_s,
                                at60.duration_s());
  r.beats = inside.size();
  return r;
}

Loaded load_model_and_song(const std::function<std::shared_ptr<const model::Generator>()>& load_model,
                           const std::filesystem::path& model_path, const std::filesystem::path& song,
                           const Options& o) {
  using Clock = std::chrono::steady_clock;
  Loaded r;
  std::exception_ptr model_failure, song_failure;
  std::atomic<bool> model_failed{false};
  auto load = [&] {
    const auto t = Clock::now();
    try {
      r.gen = load_model();
      if (!r.gen) throw internal_error("load_model_and_song: no model for ", model_path.string());
      check_model(*r.gen, o, model_path);
    } catch (...) {
      model_failure = std::current_exception();
      model_failed = true;
    }
    r.model_s = std::chrono::duration<double>(Clock::now() - t).count();
  };
  std::thread loader;
  try {
    loader = std::thread(load);
  } catch (const std::system_error&) {  // no thread to be had: the model first, then the song
    load();
  }
  try {
    r.side = read_side_inputs(o);
    const auto t0 = Clock::now();
    if (!model_failed) r.audio = audio::load_audio(song, audio::kAnalysisRateHz, audio::kMaxAudioDurationS, &model_failed);
    r.decode_s = std::chrono::duration<double>(Clock::now() - t0).count();
  } catch (...) {
    song_failure = std::current_exception();
  }
  if (loader.joinable()) loader.join();
  if (model_failure) std::rethrow_exception(model_failure);
  if (song_failure) std::rethrow_exception(song_failure);
  return r;
}

}  // namespace df::pipeline

// `danceformer evaluate --data FILE --split val [--model FILE] [--baselines LIST]`: generation for
// the held-out split (evaluate_data.h). No subcommand of its own: cmd_evaluate.cpp calls
// generate_for_split().
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/log.h"
#include "curves/tcb.h"
#include "data/dataset.h"
#include "model/config.h"
#include "model/formats.h"
#include "model/generator.h"
#include "motion/skeleton.h"
#include "evaluate_data.h"
#include "data/frame_data.h"
#include "data/key_grid.h"
#include "pipeline/steps.h"

namespace df::cli {
namespace {

// The evaluation window of a pair: times first beat + k / fps up to the last beat.
struct Window {
  double start_s = 0, fps = 0;
  int frames = 0;
};
Window window_of(const data::PairRecord& p, double last_s) {
  Window w;
  w.start_s = p.beat_times_s.front();
  w.fps = p.motion.fps;
  w.frames = static_cast<int>(std::floor((last_s - w.start_s) * w.fps + 1e-9)) + 1;
  return w;
}
Window window_of(const data::PairRecord& p) { return window_of(p, p.beat_times_s.back()); }

template <class PoseAt>
motion::MotionClip sample_window(const Window& w, PoseAt&& pose_at) {
  motion::MotionClip c;
  c.fps = w.fps;
  c.frames.reserve(static_cast<size_t>(w.frames));
  for (int k = 0; k < w.frames; ++k) c.frames.push_back(pose_at(w.start_s + k / w.fps));
  return c;
}

// Both kinds run the pipeline's steps (src/pipeline/steps.h), so that the evaluated dances are
// the ones `generate` makes from the same inputs.
motion::MotionClip danceformer_clip(const model::Generator& gen, const data::PairRecord& p, const Window& w,
                                    std::uint64_t seed) {
  const curves::Curves curves = pipeline::two_stage_curves(gen, p.beat_times_s, p.per_beat, p.per_segment, seed, {},
                                                           "generated curves for " + p.name);
  // What generate writes: the curves at 60 fps, cleaned (steps.h dance_motion).
  const motion::MotionClip dense = pipeline::dance_motion(curves, 60);
  return sample_window(w, [&](double t) { return dense.sample(t); });
}

motion::MotionClip frames_clip(const model::Generator& gen, const std::vector<model::FrameFeatures>& features,
                               const Window& w, std::uint64_t seed) {
  const motion::MotionClip dense = pipeline::dance_motion(pipeline::frames_dance(gen, features, seed));
  return sample_window(w, [&](double t) { return dense.sample(t); });
}

void check_pair(const std::string& source, const data::PairRecord& p) {
  if (p.beat_times_s.size() < 2 || p.motion.frames.empty())
    throw input_error(source, ": pair '", p.name, "' has no beats or no motion");
}

}  // namespace

motion::MotionClip reference_pair_clip(const data::PairRecord& p) {
  check_pair("reference_pair_clip", p);
  return sample_window(window_of(p), [&](double t) { return p.motion.sample(t); });
}

motion::MotionClip danceformer_pair_clip(const model::Generator& gen, const data::PairRecord& p, std::uint64_t seed) {
  check_pair("danceformer_pair_clip", p);
  return danceformer_clip(gen, p, window_of(p), seed);
}

// The grid's beats and its window (reference_grid_pair_clip).
std::vector<std::size_t> grid_beats(const data::PairRecord& p, int every, const char* what) {
  check_pair(what, p);
  std::vector<std::size_t> beats;
  if (every >= 2) beats = data::key_grid_beats(p.beat_times_s.size(), every, 0);
  if (beats.size() < 2)
    throw input_error(what, ": pair '", p.name, "' has ", beats.size(), " keys on every ", every, "-th beat; 2 needed");
  return beats;
}

motion::MotionClip reference_grid_pair_clip(const data::PairRecord& p, int every) {
  const std::vector<std::size_t> beats = grid_beats(p, every, "reference_grid_pair_clip");
  return sample_window(window_of(p, p.beat_times_s[beats.back()]), [&](double t) { return p.motion.sample(t); });
}

motion::MotionClip danceformer_grid_pair_clip(const model::Generator& gen, const data::PairRecord& p, int every,
                                              std::uint64_t seed) {
  const std::vector<std::size_t> beats = grid_beats(p, every, "danceformer_grid_pair_clip");
  const data::KeyGridPair g = data::key_grid_pair(p, beats, false);
  // The pulse's beats: the pair's music beats over the grid's span, as generate's are the song's.
  const std::vector<double> music(p.beat_times_s.begin(),
                                  p.beat_times_s.begin() + static_cast<std::ptrdiff_t>(beats.back()) + 1);
  const curves::Curves curves =
      pipeline::two_stage_curves(gen, g.times_s, g.per_beat, g.per_segment, seed, {},
                                 "generated curves for " + p.name + " on every " + std::to_string(every) + "-th beat",
                                 nullptr, nullptr, 1, every, music);
  const motion::MotionClip dense = pipeline::dance_motion(curves, 60);
  return sample_window(window_of(p, g.times_s.back()), [&](double t) { return dense.sample(t); });
}

DataEvaluation generate_for_split(const DataEvaluationInput& in) {
  for (const auto& [name, file] : in.models) {
    if (name.empty() || name == "ground_truth")
      throw usage_error("evaluate: bad row name '", name, "' for ", file.string());
    if (std::count_if(in.models.begin(), in.models.end(), [&](const auto& m) { return m.first == name; }) > 1)
      throw usage_error("evaluate: the row name '", name, "' is given twice");
  }
  // Models first: a missing or corrupt model fails before any slow work.
  std::vector<model::Generator> gens;
  for (const auto& [name, file] : in.models) gens.emplace_back(file);
  const data::Dataset ds = data::load_dataset(in.data);
  std::vector<const data::PairRecord*> pairs;
  for (const auto& p : ds.pairs)
    if (p.split == in.split) pairs.push_back(&p);
  if (pairs.empty())
    throw input_error(in.data.string(), ": no pair in the split '", in.split, "' (",
                      ds.pairs.size(), " pairs; prepare it with --split)");
  DataEvaluation out;
  for (const auto& [name, file] : in.models) out.systems.push_back({name, {}});
  const bool any_frames = std::any_of(gens.begin(), gens.end(), [](const model::Generator& g) {
    return g.config().kind == model::ModelKind::kCurveToFrames;
  });
  for (const data::PairRecord* p : pairs) {
    const auto t0 = std::chrono::steady_clock::now();
    check_pair(in.data.string(), *p);
    const Window w = window_of(*p);
    std::vector<double> beats;
    for (double b : p->beat_times_s) beats.push_back(b - w.start_s);
    out.reference.push_back({p->name, reference_pair_clip(*p), beats});
    std::optional<data::PairFrames> frames;
    if (any_frames) frames = data::pair_frame_data(*p, 60.0);
    for (size_t i = 0; i < gens.size(); ++i) {
      const bool c2f = gens[i].config().kind == model::ModelKind::kCurveToFrames;
      motion::MotionClip clip =
          c2f ? frames_clip(gens[i], frames->features, w, in.seed) : danceformer_clip(gens[i], *p, w, in.seed);
      clip.validate(in.models[i].first + " on " + p->name);
      out.systems[i].clips.push_back({in.models[i].first + ":" + p->name, std::move(clip), beats});
    }
    log_info("evaluate: ", p->name, ": ", w.frames, " frames at ", w.fps, " fps (beats ", w.start_s, " .. ",
             p->beat_times_s.back(), " s), ", gens.size(), " model(s) in ",
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), " s");
  }
  return out;
}

}  // namespace df::cli

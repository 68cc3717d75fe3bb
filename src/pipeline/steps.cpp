#include "pipeline/steps.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "curves/spline_offsets.h"
#include "pipeline/energy.h"
#include "motion/skeleton.h"

namespace df::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A hold segment has no inner offsets from its (equal) keys' line (d1 = d2 = 0): it stays at the
// held pose.
void flatten(std::array<curves::TcbParams, curves::kNumCurves>& seg) {
  for (auto& p : seg) p.d1 = p.d2 = 0;
}

// Makes each joint's key rotations sign-consecutive (dot >= 0 with the previous key: the signs
// curves::Curves evaluates them with, canonical_key_values), so that the key poses written are
// the values the curves interpolate. Where a segment's two keys are negated, the segments in
// `negate` (when given) have that joint's inner offsets d1, d2 negated too: their parameters were
// made for the keys' stored signs, and negating keys and offsets together gives the same
// rotation curve. The others (stage 2's, already relative to the canonical keys) are untouched.
void canonicalize_key_signs(curves::RawCurves& raw, const std::vector<bool>* negate = nullptr) {
  const int n = raw.num_keys();
  for (int j = 0; j < motion::kNumJoints; ++j) {
    std::vector<bool> flipped(static_cast<size_t>(n), false);
    for (int k = 1; k < n; ++k) {
      motion::Quat& q = raw.key_poses[k].local_rotations[j];
      if (motion::dot(raw.key_poses[k - 1].local_rotations[j], q) < 0) {
        q = motion::negated(q);
        flipped[static_cast<size_t>(k)] = true;
      }
    }
    if (!negate) continue;
    for (int s = 0; s + 1 < n; ++s) {
      if (!(*negate)[static_cast<size_t>(s)] || !flipped[static_cast<size_t>(s)] || !flipped[static_cast<size_t>(s) + 1])
        continue;
      for (int c = 0; c < 4; ++c) {
        curves::TcbParams& p = raw.segments[static_cast<size_t>(s)][static_cast<size_t>(curves::rotation_curve(j, c))];
        p.d1 = -p.d1;
        p.d2 = -p.d2;
      }
    }
  }
}

}  // namespace

double median_lowest_joint_m(const std::vector<motion::Pose>& poses) {
  if (poses.empty()) return 0;
  std::vector<double> low;
  low.reserve(poses.size());
  for (const auto& k : poses) {
    const auto p = motion::forward_kinematics(motion::smpl_skeleton(), k).positions_m;
    double m = p[0].y;
    for (const auto& q : p) m = std::min(m, q.y);
    low.push_back(m);
  }
  std::nth_element(low.begin(), low.begin() + low.size() / 2, low.end());
  return low[low.size() / 2];
}

void ground(std::vector<motion::Pose>& poses) {
  const double off = median_lowest_joint_m(poses);
  if (!std::isfinite(off)) return;
  for (auto& k : poses) k.root_translation_m.y -= off;
}

curves::RawCurves raw_curves(const std::vector<double>& beat_times_s, const std::vector<motion::Pose>& key_poses,
                             const std::vector<model::CurveParamVector>& params, model::CurveOffsetBase base,
                             const std::string& what) {
  curves::RawCurves raw;
  raw.beat_times_s = beat_times_s;
  raw.key_poses = key_poses;
  raw.segments.reserve(params.size());
  for (const auto& p : params) raw.segments.push_back(model::decode_curve_params(p));
  raw.validate(what);
  if (base == model::CurveOffsetBase::kSpline) {
    curves::add_spline_offsets(raw, +1);
    raw.validate(what);
  }
  return raw;
}

curves::Curves grounded_curves(curves::RawCurves raw) {
  canonicalize_key_signs(raw);
  curves::stamp_segment_keys(raw);
  curves::Curves c(raw);
  const double off = median_lowest_joint_m(c.sample(30).frames);
  if (!std::isfinite(off) || std::abs(off) <= 1e-4) return c;
  for (auto& k : raw.key_poses) k.root_translation_m.y -= off;
  curves::stamp_segment_keys(raw);
  return curves::Curves(raw);
}

motion::MotionClip dance_motion(const motion::MotionClip& dense, bool cleanup, cleanup::CleanupReport* report) {
  if (!cleanup) return dense;
  cleanup::CleanupResult r = cleanup::clean_motion(dense);
  if (report) *report = std::move(r.report);
  return std::move(r.clip);
}

motion::MotionClip dance_motion(const curves::Curves& curves, double fps, bool cleanup, cleanup::CleanupReport* report) {
  motion::MotionClip dense = curves.sample(fps);
  if (!cleanup) return dense;
  cleanup::CleanupResult r = cleanup::clean_motion(std::move(dense));  // in place: one clip in memory
  if (report) *report = std::move(r.report);
  return std::move(r.clip);
}

curves::Curves two_stage_curves(const model::Generator& gen, const std::vector<double>& key_times,
                                const std::vector<audio::StepFeatures>& per_beat,
                                const std::vector<audio::StepFeatures>& per_segment, std::uint64_t seed, Holds holds,
                                const std::string& what, StageTimes* times, EnergyGains* energy,
                                double energy_scale, int key_every, const std::vector<double>& music_beats_s,
                                double pulse_depth) {
  StageTimes local;
  StageTimes& t = times ? *times : local;
  auto t0 = Clock::now();
  std::vector<motion::Pose> keys = gen.generate_key_poses(per_beat, seed).poses;
  const bool hold_first = keys.size() > 2 && holds.first, hold_last = keys.size() > 2 && holds.last;
  const EnergyGains gains =
      calibrate_energy(keys, key_times, gen.config().energy, hold_first, hold_last, energy_scale);
  if (energy) *energy = gains;
  ground(keys);
  // Hold keys (cover_song): the neighbouring key pose repeated.
  if (hold_first) keys.front() = keys[1];
  if (hold_last) keys.back() = keys[keys.size() - 2];
  t.stage1_s = seconds_since(t0);
  t0 = Clock::now();
  const std::vector<model::CurveParamVector> params = gen.generate_curve_params(per_segment, keys, seed, true, key_every);
  t.stage2_s = seconds_since(t0);
  t0 = Clock::now();
  curves::RawCurves raw = raw_curves(key_times, keys, params, gen.config().curve_offsets, what);
  if (hold_first && !raw.segments.empty()) flatten(raw.segments.front());
  if (hold_last && !raw.segments.empty()) flatten(raw.segments.back());
  const double depth = pulse_depth >= 0 ? pulse_depth : gen.config().energy.pulse_depth_for(key_every);
  if (depth > 0) {
    // The pulse's beats: the music's within the keys' span (the last key may sit 1 ms before a
    // beat at the song's very end).
    std::vector<double> beats;
    for (double b : music_beats_s)
      if (b >= key_times.front() && b <= key_times.back()) beats.push_back(b);
    if (beats.size() >= 3) raw.pulse = {std::move(beats), depth};
  }
  raw.validate(what);
  curves::Curves c = grounded_curves(std::move(raw));
  t.curves_s = seconds_since(t0);
  return c;
}

curves::Curves refill_curves(const model::Generator& gen, const curves::RawCurves& edited,
                             const std::vector<audio::StepFeatures>& per_segment, std::uint64_t seed, int* kept,
                             StageTimes* times) {
  StageTimes local;
  StageTimes& t = times ? *times : local;
  t.stage1_s = 0;  // the key poses are the file's
  auto t0 = Clock::now();
  std::vector<bool> keep(static_cast<size_t>(edited.num_segments()));
  int n_kept = 0;
  for (int s = 0; s < edited.num_segments(); ++s) n_kept += keep[static_cast<size_t>(s)] = curves::segment_unchanged(edited, s);
  std::vector<model::CurveParamVector> params;
  if (n_kept < edited.num_segments()) params = gen.generate_curve_params(per_segment, edited.key_poses, seed);
  t.stage2_s = seconds_since(t0);
  t0 = Clock::now();
  curves::RawCurves raw;
  if (params.empty()) {
    raw = edited;
  } else {
    raw = raw_curves(edited.beat_times_s, edited.key_poses, params, gen.config().curve_offsets, "generated curves");
    raw.pulse = edited.pulse;
    for (int s = 0; s < edited.num_segments(); ++s)
      if (keep[static_cast<size_t>(s)]) raw.segments[static_cast<size_t>(s)] = edited.segments[static_cast<size_t>(s)];
  }
  // A kept segment's offsets are relative to its keys' stored signs (generate writes them
  // sign-consecutive); an edit that turns a rotation past 180 degrees negates the keys after it
  // in the curves' evaluation, and their kept segments' offsets with them.
  canonicalize_key_signs(raw, &keep);
  curves::stamp_segment_keys(raw);
  if (kept) *kept = n_kept;
  curves::Curves c(raw);
  t.curves_s = seconds_since(t0);
  return c;
}

motion::MotionClip frames_dance(const model::Generator& gen, const std::vector<model::FrameFeatures>& per_frame,
                                std::uint64_t seed) {
  motion::MotionClip clip;
  clip.fps = 60;
  clip.frames = gen.generate_frames(per_frame, seed);
  ground(clip.frames);
  return clip;
}

}  // namespace df::pipeline

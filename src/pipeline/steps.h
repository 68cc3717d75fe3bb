// The steps from the networks' outputs to the dense dance, shared by `generate` (pipeline.h),
// `evaluate --data` (apps/cli/evaluate_data.cpp) and the public API, so that all of them make
// the same dance from the same inputs (docs/GENERATE.md, docs/CLEANUP.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "audio/features.h"
#include "cleanup/cleanup.h"
#include "curves/tcb.h"
#include "model/formats.h"
#include "model/generator.h"
#include "motion/clip.h"
#include "pipeline/energy.h"

namespace df::pipeline {

// The median over the poses of the lowest joint's height (metres; 0 for no poses).
double median_lowest_joint_m(const std::vector<motion::Pose>& poses);

// Shifts every pose's root height by one constant so that the median (over the poses) of the
// lowest joint height is at the floor (y = 0). The relative motion is untouched.
void ground(std::vector<motion::Pose>& poses);

// A two-stage dance's curves from its beats, key poses and stage 2's parameters (formats.h
// layout), their offsets measured from `base` (the model's config.curve_offsets; the result's
// from the line, as RawCurves hold them), validated (`what` names it in errors).
curves::RawCurves raw_curves(const std::vector<double>& beat_times_s, const std::vector<motion::Pose>& key_poses,
                             const std::vector<model::CurveParamVector>& params, model::CurveOffsetBase base,
                             const std::string& what);

// generate's grounding of the continuous motion: between the keys the curves may rise or dip, so
// the median over the dense motion (30 fps) of the lowest joint is put at y = 0 by one constant
// shift of the root keys (the curves are translation-equivariant: docs/DESIGN.md §4, inner knots
// relative to the keys). `evaluate --data` grounds the same way, so it scores what generate writes.
// The result's key rotations are sign-consecutive (the values the curves interpolate; the same
// curves) and its segments stamped with the keys they were made for (curves::stamp_segment_keys).
curves::Curves grounded_curves(curves::RawCurves raw);

// generate's dense motion, what every output holds (docs/GENERATE.md, docs/CLEANUP.md): the
// curves sampled at `fps` from 0 s (curves::Curves::sample: before the first key the first key
// pose) and, when `cleanup` is true, cleaned by cleanup::clean_motion with the default options
// (knee limits, grounding, foot locking). `report`, when given, receives the cleanup's report.
motion::MotionClip dance_motion(const curves::Curves& curves, double fps, bool cleanup = true,
                                cleanup::CleanupReport* report = nullptr);
// The same for a motion that is dense already (the Curve-to-Frames model's 60 fps frames).
motion::MotionClip dance_motion(const motion::MotionClip& dense, bool cleanup = true,
                                cleanup::CleanupReport* report = nullptr);

// Seconds spent in the model's two stages and in building the curves.
struct StageTimes {
  double stage1_s = 0, stage2_s = 0, curves_s = 0;
};

// Keys added at the song's ends whose music beat is within half an interval of the end: their
// pose is the neighbouring key's pose repeated and their segment has no inner offsets, so the
// dance starts (ends) still (key_times.h cover_song).
struct Holds {
  bool first = false, last = false;
};

// A two-stage dance from its music features: stage 1 on the per-beat features (the key poses,
// grounded; hold keys repeated), stage 2 on the per-segment features (hold segments flattened),
// the curves through `key_times`, grounded on the dense motion (grounded_curves). The key poses'
// amplitude is calibrated by the model's energy calibration (energy.h) before the grounding,
// its targets times energy_scale (`generate --energy`); `energy`, when given, receives its gains
// (1 without a calibration and a scale of 1). key_every: the keys sit on every key_every-th
// music beat (key_times.h key_grid; stage 2's offset gain for such segments, generator.h).
// music_beats_s: the beats the keys were taken from (those inside the keys' span), the beats of the
// dance's pulse (curves/tcb.h BeatPulse) of depth pulse_depth; pulse_depth < 0: the model's for
// the grid (model::EnergyCalibration::pulse_depth_for(key_every): on a coarse grid only). No
// pulse with fewer than 3 music beats or a depth of 0.
curves::Curves two_stage_curves(const model::Generator& gen, const std::vector<double>& key_times,
                                const std::vector<audio::StepFeatures>& per_beat,
                                const std::vector<audio::StepFeatures>& per_segment, std::uint64_t seed, Holds holds,
                                const std::string& what, StageTimes* times = nullptr, EnergyGains* energy = nullptr,
                                double energy_scale = 1, int key_every = 1,
                                const std::vector<double>& music_beats_s = {}, double pulse_depth = -1);

// `generate --keyposes`: the edited dance's beats and key poses kept as given (not grounded);
// every segment whose two key poses and beat times are the ones it was made for
// (curves::segment_unchanged) keeps its stored parameters, the others get stage 2's parameters
// for the edited keys (stage 2 runs only when some segment changed). So an unedited file gives
// its own dance back, and an edit changes the parameters of the segments beside it only.
// `kept`, when given, receives the number of segments kept.
curves::Curves refill_curves(const model::Generator& gen, const curves::RawCurves& edited,
                             const std::vector<audio::StepFeatures>& per_segment, std::uint64_t seed,
                             int* kept = nullptr, StageTimes* times = nullptr);

// The Curve-to-Frames baseline's 60 fps poses for its per-frame window features, grounded.
motion::MotionClip frames_dance(const model::Generator& gen, const std::vector<model::FrameFeatures>& per_frame,
                                std::uint64_t seed);

}  // namespace df::pipeline

// What the CLI commands share about the bundled files and the dances they make (Torch-free).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "cleanup/cleanup.h"
#include "curves/tcb.h"
#include "model/formats.h"
#include "motion/clip.h"

namespace df::cli {

// The folder of the running executable (empty when /proc/self/exe cannot be read).
std::filesystem::path exe_dir();

// A file that ships with danceformer, by its path in the checkout (e.g. "models/x.dfm"):
// <exe>/../../<rel> (build/bin -> checkout), <exe>/../share/danceformer/<file name> (an
// install), ./<rel>. The first that exists, else the first candidate (so that a "missing"
// error names it).
std::filesystem::path find_bundled(const std::filesystem::path& rel);

// --model, else $DANCEFORMER_MODEL, else the bundled models/danceformer-default.dfm.
std::filesystem::path resolve_model(const std::string& given);

// The median over the poses of the lowest joint's height (metres; 0 for no poses).
double median_lowest_joint_m(const std::vector<motion::Pose>& poses);

// Shifts every pose's root height by one constant so that the median (over the poses) of the
// lowest joint height is at the floor (y = 0). The relative motion is untouched.
void ground(std::vector<motion::Pose>& poses);

// A two-stage dance's curves from its beats, key poses and stage 2's parameters (formats.h
// layout), validated (`what` names it in errors).
curves::RawCurves raw_curves(const std::vector<double>& beat_times_s, const std::vector<motion::Pose>& key_poses,
                             const std::vector<model::CurveParamVector>& params, const std::string& what);

// generate's grounding of the continuous motion: between the keys the curves may rise or dip, so
// the median over the dense motion (30 fps) of the lowest joint is put at y = 0 by one constant
// shift of the root keys (the curves are translation-equivariant: DESIGN.md §4, inner knots
// relative to the keys). `evaluate --data` grounds the same way, so it scores what generate writes.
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

}  // namespace df::cli

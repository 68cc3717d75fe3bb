// What the CLI commands share about the bundled files and the dances they make (Torch-free).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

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

}  // namespace df::cli

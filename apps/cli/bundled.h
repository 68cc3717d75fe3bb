// What the CLI commands share about the bundled files and the dances they make: the pipeline's
// (src/pipeline/bundled.h, steps.h), under the names the commands use.
#pragma once

#include "pipeline/bundled.h"
#include "pipeline/steps.h"

namespace df::cli {

using pipeline::dance_motion;
using pipeline::exe_dir;
using pipeline::find_bundled;
using pipeline::ground;
using pipeline::grounded_curves;
using pipeline::median_lowest_joint_m;
using pipeline::raw_curves;
using pipeline::resolve_model;

}  // namespace df::cli

// Writing a dance (pipeline.h) to a file, the format from the extension (docs/GENERATE.md,
// "Outputs"): what `generate -o` / `--also` and the public API's Dance::save write.
#pragma once

#include <filesystem>

#include "motion/skeleton.h"
#include "pipeline/pipeline.h"

namespace df::pipeline {

enum class OutKind { kGltf, kBvh, kFbx, kJson };
// .glb / .gltf, .bvh, .fbx, .json (any case); else usage_error naming the path.
OutKind out_kind(const std::filesystem::path& p);

struct ExportOptions {
  motion::Rig rig = motion::Rig::kSmpl;  // joint names of the .glb/.gltf/.fbx/.bvh skeleton
  bool bake = false;                     // glTF of uncleaned curves: LINEAR keys at the fps, not CUBICSPLINE
};

// Writes the dance to `path` in the format of its extension:
//   .glb / .gltf: the cleaned (dense) motion as LINEAR keys at every frame; with no cleanup the
//     curves as CUBICSPLINE keys, exact (on a beat pulse: curves::Curves::to_keyframes, within
//     0.2 mm) (or, with `bake`, LINEAR keys at the fps); the
//     Curve-to-Frames frames as LINEAR keys;
//   .bvh, .fbx: the dense motion, LINEAR keys at every frame;
//   .json: the curves JSON (io/curves_json.h: beats, key poses, curve parameters; the file to
//     edit for --keyposes), or for the Curve-to-Frames model the motion JSON.
// Throws usage_error (an unknown extension), output_error.
void write_output(const Dance& d, const std::filesystem::path& path, const ExportOptions& options = {});

}  // namespace df::pipeline

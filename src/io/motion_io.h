// Reading and writing motion in the formats of the field (docs/DESIGN.md §6-7). Every reader
// converts into the project's conventions (right-handed, y up, metres, SMPL skeleton, local
// rotations); every writer converts out of them. Errors: df::input_error / df::output_error
// naming the file and the problem; writers write atomically (no partial output on failure).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "motion/clip.h"
#include "motion/keyframes.h"
#include "motion/skeleton.h"

namespace df::io {

enum class MotionFormat { kAuto, kJson, kBvh, kGlb, kGltf, kPhantomDance, kAist, kDwm };

// "json", "bvh", "glb", "gltf", "phantomdance", "aist" (or "pkl"), "dwm"; throws usage_error.
MotionFormat parse_motion_format(std::string_view name);
// From the extension (.json, .bvh, .glb, .gltf, .pkl); a folder is Dance with Melody.
MotionFormat format_from_path(const std::filesystem::path& path);

// A .json may also be generate's curves (io/curves_json.h, "danceformer.curves"): sampled at
// kCurvesSampleFps, generate's default frame rate.
motion::MotionClip read_motion(const std::filesystem::path& path,
                               MotionFormat format = MotionFormat::kAuto);
inline constexpr double kCurvesSampleFps = 60.0;
// True when the text is a curves JSON (names "danceformer.curves" near its start).
bool is_curves_json(const std::string& text);

struct WriteOptions {
  double fps = 0;  // resample to this rate before writing; 0 keeps the clip's rate
  motion::Rig rig = motion::Rig::kSmpl;  // joint names of .glb/.gltf/.fbx/.bvh (motion::joint_name)

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

// Format from the extension: .glb / .gltf (LINEAR keys at the frames), .fbx (LINEAR keys at the
// frames), .bvh, .json.
void write_motion(const std::filesystem::path& path, const motion::MotionClip& clip,
                  const WriteOptions& options = {});

// glTF 2.0 from keyframes (LINEAR or CUBICSPLINE tracks): .glb (binary) or .gltf + .bin.
struct GltfOptions {
  motion::Rig rig = motion::Rig::kSmpl;  // the joint node names (motion::joint_name)

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};
void write_gltf(const std::filesystem::path& path, const motion::Keyframes& keyframes,
                const GltfOptions& options = {});
// The same bytes as write_gltf(path, motion::keyframes_from_clip(clip), options), one track in
// memory at a time (a 1-hour dance at 60 fps: 216 MB of keyframes less).
void write_gltf(const std::filesystem::path& path, const motion::MotionClip& clip, const GltfOptions& options = {});

}  // namespace df::io

// The individual readers and writers behind read_motion / write_motion (motion_io.h). Each
// converts into / out of the project's conventions (docs/DESIGN.md §2); docs/FORMATS.md describes
// every format and conversion. Readers throw input_error("<path>: <problem>"); writers write
// atomically and throw output_error.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "motion/clip.h"
#include "motion/keyframes.h"
#include "motion/skeleton.h"

namespace df::io {

inline constexpr int kJsonMotionVersion = 1;
inline constexpr double kPhantomDanceFps = 30.0;  // ref: ../shared/docs/SPECS.md §6.4
inline constexpr double kAistFps = 60.0;          // ref: ../shared/docs/SPECS.md §6.3

// Our JSON motion format (docs/FORMATS.md, "danceformer.motion" version 1).
motion::MotionClip parse_json_motion(const std::string& text, const std::string& source);
std::string json_motion_text(const motion::MotionClip& clip);
void write_json_motion(const std::filesystem::path& path, const motion::MotionClip& clip);

// PhantomDance JSON: Unity left-handed world rotations -> right-handed local (../shared/docs/SPECS.md §6.4).
motion::MotionClip read_phantomdance(const std::filesystem::path& path);
motion::MotionClip parse_phantomdance(const std::string& text, const std::string& source);

// AIST++ .pkl (pickle protocol 2-5 holding numpy arrays; ../shared/docs/SPECS.md §6.3).
motion::MotionClip read_aist(const std::filesystem::path& path);
motion::MotionClip parse_aist(std::span<const std::uint8_t> bytes, const std::string& source);

// BVH: any hierarchy whose joints map to SMPL by name (docs/FORMATS.md lists the names).
motion::MotionClip read_bvh(const std::filesystem::path& path);
motion::MotionClip parse_bvh(const std::string& text, const std::string& source);
// Reads the names of any rig of motion::Rig too (detect_rig: the rig most joint names belong to).
struct BvhOptions {
  motion::Rig rig = motion::Rig::kSmpl;  // the JOINT names (motion::joint_name)

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};
std::string bvh_text(const motion::MotionClip& clip, const BvhOptions& options = {});
void write_bvh(const std::filesystem::path& path, const motion::MotionClip& clip,
               const BvhOptions& options = {});

// FBX 7.4 binary (docs/FORMATS.md "FBX"): a "Null" root Model over the 24 SMPL joints as
// LimbNode Models (rest offsets as Lcl Translation, centimetres, y up), one take with LINEAR
// keys at every frame: Lcl Rotation per joint (Euler XYZ degrees, unwrapped along time) and the
// root's Lcl Translation; the .glb's proxy figure as a Mesh skinned by a Cluster per joint.
struct FbxOptions {
  std::string root_name = "Armature";  // the Null Model above the skeleton
  int zlib_level = 1;                  // deflate level of the key arrays (1 = fastest)
  bool mesh = true;                    // the proxy figure (io/proxy_mesh.h), skinned
  motion::Rig rig = motion::Rig::kSmpl;  // the LimbNode Model names (motion::joint_name)

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};
// The file's bytes; errors name `target`.
std::string fbx_bytes(const motion::MotionClip& clip, const FbxOptions& options = {},
                      const std::string& target = "fbx");
void write_fbx(const std::filesystem::path& path, const motion::MotionClip& clip,
               const FbxOptions& options = {});
// The Euler XYZ angles (degrees, R = Rz * Ry * Rx) the FBX keys of a joint hold, frame by frame:
// consecutive keys differ by at most 180 degrees per channel.
std::vector<std::array<double, 3>> fbx_euler_degrees(const motion::MotionClip& clip, int joint);

// glTF 2.0 (.glb or .gltf): the SMPL-named joint nodes (or those of any motion::Rig) of the first animation, sampled at the
// keys' rate when they are uniform, else at 30 fps.
motion::MotionClip read_gltf(const std::filesystem::path& path);

}  // namespace df::io

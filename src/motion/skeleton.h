// The SMPL 24-joint skeleton: names, parents, rest offsets in metres (docs/DESIGN.md §2,
// ../shared/docs/SPECS.md §6.1-6.2). One subject-invariant skeleton with unified limb lengths.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "motion/math.h"

namespace df::motion {

inline constexpr int kNumJoints = 24;
inline constexpr int kNoParent = -1;

template <typename T>
using PerJoint = std::array<T, kNumJoints>;

struct Skeleton {
  // SMPL names as the PhantomDance / Unity SMPL rig spells them (Pelvis, L_Hip, ...).
  PerJoint<std::string_view> names;
  // Parent index of each joint, kNoParent for the root; every parent index is lower than its
  // child's (topological order).
  PerJoint<int> parents;
  // Offset of each joint from its parent in the rest pose, metres, in the parent's frame
  // (the rest pose has identity local rotations). The root's is zero.
  PerJoint<Vec3> rest_offsets_m;

  // Rest-pose world positions with the root at the origin.
  PerJoint<Vec3> rest_positions_m() const;
  // Index of a joint by its SMPL name; also accepts the snake_case smplx names
  // ("left_hip") and the "m_avg_" prefix of the official Unity model. Case-insensitive.
  std::optional<int> find(std::string_view name) const;
  // The joints in tree levels: level 0 = the root, level k = joints whose parent is in level k-1.
  std::vector<std::vector<int>> levels() const;
};

// The unified SMPL skeleton: mean SMPL rest offsets (ref: Stanford-TML/EDGE vis.py smpl_offsets,
// ../shared/docs/SPECS.md §6.2). The rest pelvis sits at the origin; a pose's root translation is the pelvis's
// world position.
const Skeleton& smpl_skeleton();

// The joint's left-right counterpart in SMPL order (L_Hip <-> R_Hip, ...; the spine, neck and
// head are their own).
int mirror_joint(int joint);

// The joint naming conventions of the tools the writers feed (docs/FORMATS.md, "Rig names"):
// the same 24 joints, hierarchy and rest offsets, only the names differ.
//   kSmpl:   Skeleton::names (Pelvis, L_Hip, ...), today's output
//   kMixamo: Mixamo's "mixamorig:" bones (mixamorig:Hips, mixamorig:LeftUpLeg, ...)
//   kUnreal: the UE4 Mannequin's bones (pelvis, thigh_l, spine_01, ...)
//   kUnity:  Unity's HumanBodyBones (Hips, LeftUpperLeg, Spine, Chest, UpperChest, ...)
enum class Rig { kSmpl, kMixamo, kUnreal, kUnity };
inline constexpr std::array<Rig, 4> kRigs = {Rig::kSmpl, Rig::kMixamo, Rig::kUnreal, Rig::kUnity};

// "smpl", "mixamo", "unreal", "unity".
std::string_view rig_name(Rig rig);
// Case-insensitive inverse of rig_name; throws df::usage_error naming the valid choices.
Rig rig_from_string(std::string_view name);
// "smpl, mixamo, unreal, unity" (for help texts and errors).
std::string rig_choices();
// The name the rig gives an SMPL joint (joint_name(0, Rig::kMixamo) == "mixamorig:Hips").
std::string_view joint_name(int joint, Rig rig);
// The SMPL joint a rig's name stands for, case-insensitive; Mixamo names are also accepted
// without their "mixamorig:" namespace, with another one ("mixamorig1:Hips", "Hips") or with
// its colon dropped, as three.js does ("mixamorigHips").
std::optional<int> find_rig_joint(std::string_view name, Rig rig);
// The rig (Mixamo, Unreal or Unity) most of a file's joint `names` belong to (find_rig_joint),
// for readers of files written with --rig; nullopt unless its count of names exceeds
// `baseline_matches` (how many of the names the reader's own SMPL name mapping knows).
std::optional<Rig> detect_rig(std::span<const std::string> names, int baseline_matches);

}  // namespace df::motion

// PhantomDance motion JSON (libuyu/PhantomDanceDataset README, ../shared/docs/SPECS.md §6.4): 30 fps,
// bone_name [N], root_positions T x 3 (metres), rotations T x N x 4 (X, Y, Z, W), all in Unity's
// left-handed WORLD frame (x right, y up, z forward).
#include <string>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/json_util.h"

namespace df::io {

using motion::kNumJoints;
using motion::Quat;
using motion::Vec3;

motion::MotionClip parse_phantomdance(const std::string& text, const std::string& source) {
  const auto& sk = motion::smpl_skeleton();
  const nlohmann::json doc = df::parse_json(text, source);
  if (!doc.is_object()) throw input_error(source, ": the top level is not a JSON object");
  // The older toolkit's MotionDataPlayer.cs reads "name" instead of "bone_name".
  const char* names_key = doc.contains("bone_name") ? "bone_name" : "name";
  const auto& names = detail::member(doc, names_key, source);
  detail::expect_array(names, 0, source, std::string("\"") + names_key + "\"");
  const size_t n_bones = names.size();
  std::vector<int> bone_joint(n_bones);
  std::array<bool, kNumJoints> seen{};
  for (size_t b = 0; b < n_bones; ++b) {
    if (!names[b].is_string()) throw input_error(source, ": bone name ", b, " is not a string");
    const std::string name = names[b].get<std::string>();
    const auto j = sk.find(name);
    if (!j) throw input_error(source, ": unknown joint name \"", name, "\" (not an SMPL bone)");
    if (seen[*j]) throw input_error(source, ": bone \"", name, "\" is listed twice");
    seen[*j] = true;
    bone_joint[b] = *j;
  }
  for (int j = 0; j < kNumJoints; ++j) {
    if (!seen[j]) throw input_error(source, ": SMPL bone \"", sk.names[j], "\" is missing from \"", names_key, "\"");
  }
  const auto& pos = detail::member(doc, "root_positions", source);
  const auto& rots = detail::member(doc, "rotations", source);
  detail::expect_array(pos, 0, source, "\"root_positions\"");
  detail::expect_array(rots, pos.size(), source, "\"rotations\" (one entry per frame of \"root_positions\")");
  if (pos.empty()) throw input_error(source, ": the motion has no frames");

  motion::MotionClip clip;
  clip.fps = kPhantomDanceFps;
  clip.frames.resize(pos.size());
  for (size_t t = 0; t < pos.size(); ++t) {
    const std::string where = "frame " + std::to_string(t);
    const Vec3 p = detail::vec3(pos[t], source, where + " root position");
    // ref: ../shared/docs/SPECS.md §6.4 (UnityGLTF CoordinateSpaceConversionScale (-1, 1, 1)):
    // position (x, y, z) -> (-x, y, z); quaternion (x, y, z, w) -> (x, -y, -z, w).
    clip.frames[t].root_translation_m = {-p.x, p.y, p.z};
    detail::expect_array(rots[t], n_bones, source, where + " rotations");
    motion::PerJoint<Quat> world{};
    for (size_t b = 0; b < n_bones; ++b) {
      const Quat u = detail::quat(rots[t][b], source, where + " bone " + names[b].get<std::string>());
      // The official SMPL rig's initial (T-pose) world rotations are all identity
      // (Official_SMPL_bone_map.json), so G'_j = G_j (ref: Json2yaml.cs globalRotation2localRotation).
      world[bone_joint[b]] = Quat{u.x, -u.y, -u.z, u.w};
    }
    // ref: ../shared/docs/SPECS.md §6.4: local_j = (G'_parent)^-1 * G'_j, the root keeps G'_0.
    clip.frames[t].local_rotations = motion::world_to_local(sk, world);
  }
  clip.validate(source);
  return clip;
}

motion::MotionClip read_phantomdance(const std::filesystem::path& path) {
  return parse_phantomdance(read_file_text(path, 1ull << 31), path.string());
}

}  // namespace df::io

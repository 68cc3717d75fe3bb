// Our JSON motion format, "danceformer.motion" version 1 (docs/FORMATS.md).
#include <string>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/json_util.h"

namespace df::io {

using motion::kNumJoints;
using motion::smpl_skeleton;

namespace {
constexpr const char* kFormatName = "danceformer.motion";
}

motion::MotionClip parse_json_motion(const std::string& text, const std::string& source) {
  const nlohmann::json doc = df::parse_json(text, source);
  if (!doc.is_object()) throw input_error(source, ": the top level is not a JSON object");
  const auto& fmt = detail::member(doc, "format", source);
  if (!fmt.is_string() || fmt.get<std::string>() != kFormatName) {
    throw input_error(source, ": \"format\" must be \"", kFormatName, "\"");
  }
  const auto& ver = detail::member(doc, "version", source);
  if (!ver.is_number_integer() || ver.get<int>() < 1 || ver.get<int>() > kJsonMotionVersion) {
    throw input_error(source, ": unsupported \"version\" ", ver.dump(), " (this build reads 1..",
                      kJsonMotionVersion, ")");
  }
  motion::MotionClip clip;
  clip.fps = detail::number(detail::member(doc, "fps", source), source, "\"fps\"");
  if (clip.fps <= 0 || clip.fps > 10000) {
    throw input_error(source, ": \"fps\" must be in (0, 10000] (got ", clip.fps, ")");
  }
  // Column order of the rotations: the file's joint list, mapped to SMPL by name.
  const auto& joints = detail::member(detail::member(doc, "skeleton", source), "joints", source);
  detail::expect_array(joints, kNumJoints, source, "\"skeleton.joints\"");
  std::array<int, kNumJoints> column_joint{};
  std::array<bool, kNumJoints> seen{};
  for (int c = 0; c < kNumJoints; ++c) {
    if (!joints[c].is_string()) throw input_error(source, ": \"skeleton.joints\"[", c, "] is not a string");
    const std::string name = joints[c].get<std::string>();
    const auto j = smpl_skeleton().find(name);
    if (!j) throw input_error(source, ": unknown joint name \"", name, "\" (not an SMPL joint)");
    if (seen[*j]) throw input_error(source, ": joint \"", name, "\" is listed twice");
    seen[*j] = true;
    column_joint[c] = *j;
  }
  const auto& trans = detail::member(doc, "root_translation_m", source);
  const auto& rots = detail::member(doc, "rotations_xyzw", source);
  detail::expect_array(trans, 0, source, "\"root_translation_m\"");
  detail::expect_array(rots, trans.size(), source, "\"rotations_xyzw\" (one entry per frame)");
  if (trans.empty()) throw input_error(source, ": the motion has no frames");
  clip.frames.resize(trans.size());
  for (size_t t = 0; t < trans.size(); ++t) {
    const std::string where = "frame " + std::to_string(t);
    clip.frames[t].root_translation_m = detail::vec3(trans[t], source, where + " root translation");
    detail::expect_array(rots[t], kNumJoints, source, where + " rotations");
    for (int c = 0; c < kNumJoints; ++c) {
      clip.frames[t].local_rotations[column_joint[c]] =
          detail::quat(rots[t][c], source, where + " joint " + joints[c].get<std::string>());
    }
  }
  clip.validate(source);
  return clip;
}

std::string json_motion_text(const motion::MotionClip& clip) {
  const auto& sk = smpl_skeleton();
  std::string out;
  out.reserve(clip.frames.size() * 1400 + 4096);
  out += "{\n  \"format\": \"danceformer.motion\",\n  \"version\": 1,\n";
  out += "  \"generator\": \"danceformer\",\n  \"fps\": ";
  detail::append_number(out, clip.fps);
  out += ",\n  \"skeleton\": {\n    \"joints\": [";
  for (int j = 0; j < kNumJoints; ++j) {
    out += j ? ", \"" : "\"";
    out += sk.names[j];
    out += '"';
  }
  out += "],\n    \"parents\": [";
  for (int j = 0; j < kNumJoints; ++j) {
    if (j) out += ", ";
    out += std::to_string(sk.parents[j]);
  }
  out += "],\n    \"rest_offsets_m\": [";
  for (int j = 0; j < kNumJoints; ++j) {
    const auto& o = sk.rest_offsets_m[j];
    out += j ? ", [" : "[";
    detail::append_number(out, o.x); out += ", ";
    detail::append_number(out, o.y); out += ", ";
    detail::append_number(out, o.z); out += "]";
  }
  out += "]\n  },\n  \"root_translation_m\": [\n";
  for (size_t t = 0; t < clip.frames.size(); ++t) {
    const auto& p = clip.frames[t].root_translation_m;
    out += "    [";
    detail::append_number(out, p.x); out += ", ";
    detail::append_number(out, p.y); out += ", ";
    detail::append_number(out, p.z);
    out += t + 1 < clip.frames.size() ? "],\n" : "]\n";
  }
  out += "  ],\n  \"rotations_xyzw\": [\n";
  for (size_t t = 0; t < clip.frames.size(); ++t) {
    out += "    [";
    for (int j = 0; j < kNumJoints; ++j) {
      const auto q = motion::normalized(clip.frames[t].local_rotations[j]);
      out += j ? ", [" : "[";
      detail::append_number(out, q.x); out += ", ";
      detail::append_number(out, q.y); out += ", ";
      detail::append_number(out, q.z); out += ", ";
      detail::append_number(out, q.w); out += "]";
    }
    out += t + 1 < clip.frames.size() ? "],\n" : "]\n";
  }
  out += "  ]\n}\n";
  return out;
}

void write_json_motion(const std::filesystem::path& path, const motion::MotionClip& clip) {
  write_file_atomic(path, json_motion_text(clip));
}

}  // namespace df::io

#include "io/curves_json.h"

#include <nlohmann/json.hpp>

#include <cstdio>

#include "base/error.h"
#include "base/json_file.h"
#include "base/file.h"
#include "base/log.h"

namespace df::io {

namespace {

using nlohmann::json;

const char* kParamOrder[curves::kNumParams] = {"tension", "continuity", "bias", "u1",
                                               "d1",      "u2",         "d2"};

json skeleton_json() {
  const auto& sk = motion::smpl_skeleton();
  json joints = json::array();
  for (int j = 0; j < motion::kNumJoints; ++j) {
    const auto& o = sk.rest_offsets_m[j];
    joints.push_back({{"name", std::string(sk.names[j])},
                      {"parent", sk.parents[j]},
                      {"rest_offset_m", {o.x, o.y, o.z}}});
  }
  return joints;
}

// Field access with errors naming the path.
const json& field(const json& obj, const char* key, const std::string& where) {
  if (!obj.is_object()) throw std::runtime_error(where + " is not an object");
  auto it = obj.find(key);
  if (it == obj.end()) throw std::runtime_error(where + " has no \"" + key + "\"");
  return *it;
}
double number(const json& v, const std::string& where) {
  if (!v.is_number()) throw std::runtime_error(where + " is not a number");
  return v.get<double>();
}
const json& array_of(const json& v, size_t n, const std::string& where) {
  if (!v.is_array()) throw std::runtime_error(where + " is not an array");
  if (n != static_cast<size_t>(-1) && v.size() != n) {
    throw std::runtime_error(where + " has " + std::to_string(v.size()) + " elements, expected " +
                             std::to_string(n));
  }
  return v;
}

}  // namespace

std::string curves_to_json(const curves::RawCurves& raw) {
  const std::string e = raw.validation_error();
  if (!e.empty()) throw internal_error("curves_to_json: invalid curves: ", e);
  json j;
  j["format"] = kCurvesFormat;
  j["version"] = raw.pulse.depth > 0 ? kCurvesVersion : 1;
  j["units"] = {{"time", "s"}, {"root_translation", "m"}, {"rotation", "unit quaternion xyzw"}};
  json names = json::array();
  for (int c = 0; c < curves::kNumCurves; ++c) names.push_back(curves::curve_name(c));
  j["curves"] = names;
  j["parameters"] = {"tension", "continuity", "bias", "u1", "d1", "u2", "d2"};
  j["skeleton"] = skeleton_json();
  j["beat_times_s"] = raw.beat_times_s;
  json keys = json::array();
  for (const auto& p : raw.key_poses) {
    json rot = json::array();
    for (const auto& q : p.local_rotations) rot.push_back({q.x, q.y, q.z, q.w});
    keys.push_back({{"root_translation_m",
                     {p.root_translation_m.x, p.root_translation_m.y, p.root_translation_m.z}},
                    {"rotations_xyzw", rot}});
  }
  j["key_poses"] = keys;
  json segs = json::array();
  for (const auto& seg : raw.segments) {
    json s = json::array();
    for (const auto& p : seg) s.push_back({p.tension, p.continuity, p.bias, p.u1, p.d1, p.u2, p.d2});
    segs.push_back(s);
  }
  j["segments"] = segs;
  if (!raw.segment_keys.empty()) {
    json keys_of = json::array();
    for (std::uint64_t h : raw.segment_keys) {
      char hex[17];
      std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
      keys_of.push_back(hex);
    }
    j["segment_keys"] = keys_of;
  }
  if (raw.pulse.depth > 0) j["pulse"] = {{"depth", raw.pulse.depth}, {"beat_times_s", raw.pulse.beat_times_s}};
  return j.dump() + "\n";
}

curves::RawCurves curves_from_json(const std::string& text, const std::string& source) {
  const json j = df::parse_json(text, source);
  curves::RawCurves raw;
  try {
    const json& fmt = field(j, "format", "the document");
    if (!fmt.is_string() || fmt.get<std::string>() != kCurvesFormat) {
      throw std::runtime_error(std::string("\"format\" is not \"") + kCurvesFormat + "\"");
    }
    const json& ver = field(j, "version", "the document");
    if (!ver.is_number_integer() || ver.get<int>() < 1 || ver.get<int>() > kCurvesVersion) {
      throw std::runtime_error("unsupported \"version\" " + ver.dump() + " (this build reads 1 to " +
                               std::to_string(kCurvesVersion) + ")");
    }
    const json& beats = array_of(field(j, "beat_times_s", "the document"), -1, "beat_times_s");
    for (size_t k = 0; k < beats.size(); ++k)
      raw.beat_times_s.push_back(number(beats[k], "beat_times_s[" + std::to_string(k) + "]"));
    const json& keys = array_of(field(j, "key_poses", "the document"), -1, "key_poses");
    for (size_t k = 0; k < keys.size(); ++k) {
      const std::string w = "key_poses[" + std::to_string(k) + "]";
      motion::Pose p;
      const json& r = array_of(field(keys[k], "root_translation_m", w), 3, w + ".root_translation_m");
      p.root_translation_m = {number(r[0], w), number(r[1], w), number(r[2], w)};
      const json& rots =
          array_of(field(keys[k], "rotations_xyzw", w), motion::kNumJoints, w + ".rotations_xyzw");
      for (int jn = 0; jn < motion::kNumJoints; ++jn) {
        const std::string wq = w + ".rotations_xyzw[" + std::to_string(jn) + "]";
        const json& q = array_of(rots[jn], 4, wq);
        p.local_rotations[jn] = {number(q[0], wq), number(q[1], wq), number(q[2], wq),
                                 number(q[3], wq)};
      }
      raw.key_poses.push_back(p);
    }
    const json& segs = array_of(field(j, "segments", "the document"), -1, "segments");
    for (size_t k = 0; k < segs.size(); ++k) {
      const std::string w = "segments[" + std::to_string(k) + "]";
      const json& s = array_of(segs[k], curves::kNumCurves, w);
      std::array<curves::TcbParams, curves::kNumCurves> seg;
      for (int c = 0; c < curves::kNumCurves; ++c) {
        const std::string wc = w + "[" + std::to_string(c) + "]";
        const json& v = array_of(s[c], curves::kNumParams, wc);
        double x[curves::kNumParams];
        for (int i = 0; i < curves::kNumParams; ++i)
          x[i] = number(v[i], wc + " (" + kParamOrder[i] + ")");
        seg[c] = {x[0], x[1], x[2], x[3], x[4], x[5], x[6]};
      }
      raw.segments.push_back(seg);
    }
    if (auto it = j.find("segment_keys"); it != j.end()) {
      const json& keys_of = array_of(*it, -1, "segment_keys");
      for (size_t k = 0; k < keys_of.size(); ++k) {
        const std::string w = "segment_keys[" + std::to_string(k) + "]";
        const json& v = keys_of[k];
        const std::string hex = v.is_string() ? v.get<std::string>() : std::string();
        if (hex.size() != 16 || hex.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)
          throw std::runtime_error(w + " is not a string of 16 hex digits");
        raw.segment_keys.push_back(std::stoull(hex, nullptr, 16));
      }
      if (raw.segment_keys.size() != raw.segments.size()) {
        // Keys and segments deleted or added by hand: which segment was made for which keys is
        // no longer known; every segment counts as edited.
        log_warn(source, ": ", raw.segment_keys.size(), " segment_keys for ", raw.segments.size(),
                 " segments: ignored (every segment is treated as edited)");
        raw.segment_keys.clear();
      }
    }
    if (auto it = j.find("pulse"); it != j.end()) {
      raw.pulse.depth = number(field(*it, "depth", "pulse"), "pulse.depth");
      const json& pb = array_of(field(*it, "beat_times_s", "pulse"), -1, "pulse.beat_times_s");
      for (size_t k = 0; k < pb.size(); ++k)
        raw.pulse.beat_times_s.push_back(number(pb[k], "pulse.beat_times_s[" + std::to_string(k) + "]"));
    }
  } catch (const std::runtime_error& e) {
    throw input_error(source, ": ", e.what());
  }
  raw.validate(source);
  return raw;
}

void write_curves_json(const std::filesystem::path& path, const curves::RawCurves& raw) {
  const std::string text = curves_to_json(raw);
  write_file_atomic(path, text);
}

curves::RawCurves read_curves_json(const std::filesystem::path& path) {
  return curves_from_json(read_file_text(path, 1ull << 30), path.string());
}

}  // namespace df::io

// glTF 2.0 writer (../shared/docs/SPECS.md §4, layout of §4.8): a non-joint "Armature" root, one node per SMPL
// joint (SMPL names, rest offsets as translations, identity rest rotations), a skin with inverse
// bind matrices, a proxy mesh (a box per bone, each skinned rigidly to one joint) and one
// animation with LINEAR or CUBICSPLINE samplers. .glb (one binary file) or .gltf + .bin.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/file.h"
#include "io/motion_io.h"
#include "io/proxy_mesh.h"
#include "motion/skeleton.h"

namespace df::io {

using motion::Interpolation;
using motion::kNumJoints;
using motion::Quat;
using motion::Vec3;
using nlohmann::json;

namespace {

constexpr int kFloat = 5126, kUnsignedByte = 5121, kUnsignedShort = 5123;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kFirstJointNode = 1;  // node 0 is "Armature"

class GltfBuilder {
 public:
  // Appends raw bytes as a new bufferView (4-byte aligned); returns its index.
  int add_view(const void* data, size_t bytes, int target = 0) {
    while (bin_.size() % 4) bin_.push_back(0);
    json v = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    const auto* p = static_cast<const std::uint8_t*>(data);
    bin_.insert(bin_.end(), p, p + bytes);
    views_.push_back(v);
    return static_cast<int>(views_.size()) - 1;
  }
  int add_accessor(int view, int component, size_t count, const char* type, json min = nullptr,
                   json max = nullptr) {
    json a = {{"bufferView", view}, {"componentType", component}, {"count", count}, {"type", type}};
    if (!min.is_null()) a["min"] = min;
    if (!max.is_null()) a["max"] = max;
    accessors_.push_back(a);
    return static_cast<int>(accessors_.size()) - 1;
  }
  int add_floats(const std::vector<float>& f, size_t count, const char* type, int target = 0,
                 bool bounds = false) {
    const size_t n = f.size() / count;
    json mn = nullptr, mx = nullptr;
    if (bounds) {
      mn = json::array(); mx = json::array();
      for (size_t c = 0; c < n; ++c) {
        float lo = f[c], hi = f[c];
        for (size_t i = 0; i < count; ++i) { lo = std::min(lo, f[i * n + c]); hi = std::max(hi, f[i * n + c]); }
        mn.push_back(lo); mx.push_back(hi);
      }
    }
    return add_accessor(add_view(f.data(), f.size() * sizeof(float), target), kFloat, count, type, mn, mx);
  }
  std::vector<std::uint8_t>& bin() { return bin_; }
  json& views() { return views_; }
  json& accessors() { return accessors_; }

 private:
  std::vector<std::uint8_t> bin_;
  json views_ = json::array();
  json accessors_ = json::array();
};

template <typename T>
void push_value(std::vector<float>& out, const T& v);
template <>
void push_value(std::vector<float>& out, const Vec3& v) {
  out.insert(out.end(), {float(v.x), float(v.y), float(v.z)});
}
template <>
void push_value(std::vector<float>& out, const Quat& q) {
  out.insert(out.end(), {float(q.x), float(q.y), float(q.z), float(q.w)});
}

std::vector<float> key_times(const std::vector<double>& times_s, const std::filesystem::path& path) {
  std::vector<float> t(times_s.size());
  for (size_t k = 0; k < t.size(); ++k) {
    t[k] = static_cast<float>(times_s[k]);
    if (k > 0 && !(t[k] > t[k - 1])) {
      throw output_error(path.string(), ": key times ", times_s[k - 1], " and ", times_s[k],
                         " s are not distinct in single precision");
    }
  }
  return t;
}

// Output values of a track as glTF stores them. Rotations: normalised and hemisphere-continuous
// (the whole (in, value, out) triple of a cubic key flips with its value), a_1 = b_n = 0.
template <typename T>
std::vector<float> track_outputs(motion::Track<T> tr) {
  const bool cubic = tr.interpolation == Interpolation::kCubicSpline;
  const int n = tr.num_keys();
  if constexpr (std::is_same_v<T, Quat>) {
    for (int k = 0; k < n; ++k) {
      const int vi = cubic ? 3 * k + 1 : k;
      const double len = motion::norm(tr.values[vi]);
      bool flip = false;
      if (k > 0) flip = motion::dot(tr.value(k - 1), tr.values[vi]) < 0;
      if (cubic) {
        // The whole (in, value, out) triple is scaled by 1 / |value| and takes the value's sign:
        // the played rotation normalise(curve) then keeps its value and first derivative at
        // the key; between keys whose values are not unit the file only approximates the curve
        // (docs/CURVES.md, "Export").
        for (int c = 0; c < 3; ++c) {
          Quat& q = tr.values[3 * k + c];
          const double s = (flip ? -1.0 : 1.0) / len;
          q = {q.x * s, q.y * s, q.z * s, q.w * s};
        }
      } else {
        tr.values[vi] = motion::normalized(tr.values[vi]);
        if (flip) tr.values[vi] = motion::negated(tr.values[vi]);
      }
    }
  }
  if (cubic) {
    tr.values.front() = T{};
    tr.values.back() = T{};
    if constexpr (std::is_same_v<T, Quat>) {
      tr.values.front().w = 0;
      tr.values.back().w = 0;
    }
  }
  std::vector<float> out;
  for (const auto& v : tr.values) push_value(out, v);
  return out;
}

}  // namespace

namespace {

void check_gltf_path(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != "glb" && ext != "gltf") {
    throw usage_error(path.string(), ": a glTF file must end in .glb or .gltf");
  }
}

// The tracks of write_gltf_from: from keyframes, or built one at a time from a clip (LINEAR keys
// at every frame, the tracks of motion::keyframes_from_clip, never all in memory at once).
struct KeyframeSource {
  const motion::Keyframes& k;
  const motion::Track<Vec3>& root() const { return k.root_translation_m; }
  const motion::Track<Quat>& rotation(int j) const { return k.rotations[j]; }
  std::size_t bin_bytes() const {  // an upper bound of the tracks' floats (shared times counted per track)
    std::size_t b = 4 * (k.root_translation_m.times_s.size() + 3 * k.root_translation_m.values.size()) + 8;
    for (const auto& r : k.rotations) b += 4 * (r.times_s.size() + 4 * r.values.size()) + 8;
    return b;
  }
};
struct ClipSource {
  const motion::MotionClip& clip;
  motion::Track<Vec3> root_track = motion::root_track_from_clip(clip);
  const motion::Track<Vec3>& root() const { return root_track; }
  motion::Track<Quat> rotation(int j) const { return motion::rotation_track_from_clip(clip, j); }
  std::size_t bin_bytes() const {
    const std::size_t n = clip.frames.size();
    return 4 * (n + 3 * n) + 8 + kNumJoints * (4 * (n + 4 * n) + 8);
  }
};

// Node 0 "Armature", the joints (rest offsets as translations, --rig names), then "Body".
json skeleton_nodes(const GltfOptions& options) {
  const auto& sk = motion::smpl_skeleton();
  json nodes = json::array();
  nodes.push_back({{"name", "Armature"}, {"children", {kFirstJointNode}}});
  std::vector<json> children(kNumJoints, json::array());
  for (int j = 1; j < kNumJoints; ++j) children[sk.parents[j]].push_back(kFirstJointNode + j);
  for (int j = 0; j < kNumJoints; ++j) {
    const Vec3& o = sk.rest_offsets_m[j];
    json n = {{"name", std::string(motion::joint_name(j, options.rig))}};
    if (j > 0) n["translation"] = {float(o.x), float(o.y), float(o.z)};
    if (!children[j].empty()) n["children"] = children[j];
    nodes.push_back(n);
  }
  nodes.push_back({{"name", "Body"}, {"mesh", 0}, {"skin", 0}});
  return nodes;
}

// Inverse bind matrices: the rest pose has identity rotations, so IBM_j = translate(-J_j^rest)
// (../shared/docs/SPECS.md §4.4); column-major, the translation in elements 12-14. The node translations
// are floats, so the matrices use the float-rounded rest positions (a tight bind).
std::vector<float> inverse_bind_matrices() {
  const auto& sk = motion::smpl_skeleton();
  std::vector<float> ibm;
  std::array<std::array<float, 3>, kNumJoints> rest{};
  for (int j = 0; j < kNumJoints; ++j) {
    const Vec3& o = sk.rest_offsets_m[j];
    std::array<float, 3> off = {float(o.x), float(o.y), float(o.z)};
    if (j == 0) off = {0, 0, 0};
    for (int c = 0; c < 3; ++c) rest[j][c] = (j ? rest[sk.parents[j]][c] : 0.f) + off[c];
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -rest[j][0], -rest[j][1], -rest[j][2], 1};
    ibm.insert(ibm.end(), m, m + 16);
  }
  return ibm;
}

// The proxy mesh's primitive (attributes and indices), its buffers appended to g.
json add_proxy_mesh(GltfBuilder& g) {
  const ProxyMesh mesh = proxy_mesh();
  const size_t nv = mesh.positions.size() / 3;
  const int pos_acc = g.add_floats(mesh.positions, nv, "VEC3", kArrayBuffer, true);
  const int nrm_acc = g.add_floats(mesh.normals, nv, "VEC3", kArrayBuffer);
  const int jnt_acc = g.add_accessor(g.add_view(mesh.joints.data(), mesh.joints.size(), kArrayBuffer),
                                     kUnsignedByte, nv, "VEC4");
  const int wgt_acc = g.add_floats(mesh.weights, nv, "VEC4", kArrayBuffer);
  const int idx_acc = g.add_accessor(
      g.add_view(mesh.indices.data(), mesh.indices.size() * sizeof(std::uint16_t), kElementArrayBuffer),
      kUnsignedShort, mesh.indices.size(), "SCALAR");
  return {{"attributes", {{"POSITION", pos_acc}, {"NORMAL", nrm_acc}, {"JOINTS_0", jnt_acc}, {"WEIGHTS_0", wgt_acc}}},
          {"indices", idx_acc}, {"mode", 4}};
}

// The animation "Dance": one sampler per track; tracks with the same key times share the input
// accessor.
template <typename Source>
json add_animation(GltfBuilder& g, const Source& src, const std::filesystem::path& path) {
  json samplers = json::array(), channels = json::array();
  std::map<std::vector<float>, int> inputs;
  auto add_track = [&](const auto& tr, int node, const char* target_path, const char* type) {
    const auto times = key_times(tr.times_s, path);
    auto it = inputs.find(times);
    if (it == inputs.end()) it = inputs.emplace(times, g.add_floats(times, times.size(), "SCALAR", 0, true)).first;
    const auto out = track_outputs(tr);
    const size_t per = std::strcmp(type, "VEC4") == 0 ? 4 : 3;
    const int out_acc = g.add_floats(out, out.size() / per, type);
    const bool cubic = tr.interpolation == Interpolation::kCubicSpline;
    samplers.push_back({{"input", it->second}, {"output", out_acc},
                        {"interpolation", cubic ? "CUBICSPLINE" : "LINEAR"}});
    channels.push_back({{"sampler", samplers.size() - 1},
                        {"target", {{"node", node}, {"path", target_path}}}});
  };
  // The binary chunk's final size (an upper bound: shared key times counted per track),
  // reserved: growing it by doubling would hold up to three copies of it at a reallocation
  // (a 1-hour dance at 60 fps: 90 MB each).
  g.bin().reserve(g.bin().size() + 64 + src.bin_bytes());
  add_track(src.root(), kFirstJointNode, "translation", "VEC3");
  for (int j = 0; j < kNumJoints; ++j) add_track(src.rotation(j), kFirstJointNode + j, "rotation", "VEC4");
  return {{"name", "Dance"}, {"samplers", samplers}, {"channels", channels}};
}

// .gltf: the JSON beside a .bin (both or neither written); else .glb.
void write_document(const std::filesystem::path& path, json& doc, std::vector<std::uint8_t>& bin) {
  while (bin.size() % 4) bin.push_back(0);
  if (lower_extension(path) == "gltf") {
    std::filesystem::path bin_path = path;
    bin_path.replace_extension(".bin");
    doc["buffers"] = {{{"byteLength", bin.size()}, {"uri", bin_path.filename().string()}}};
    write_file_atomic(bin_path, std::string(bin.begin(), bin.end()));
    try {
      write_file_atomic(path, doc.dump(1) + "\n");
    } catch (...) {
      std::error_code ec;
      std::filesystem::remove(bin_path, ec);
      throw;
    }
    return;
  }
  doc["buffers"] = {{{"byteLength", bin.size()}}};
  // ref: glTF 2.0 §4.4 (GLB): header, JSON chunk padded with spaces, BIN chunk padded with zeros.
  std::string js = doc.dump();
  while (js.size() % 4) js += ' ';
  auto u32 = [](std::string& s, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  const std::uint32_t total = 12 + 8 + static_cast<std::uint32_t>(js.size()) + 8 + static_cast<std::uint32_t>(bin.size());
  std::string head, bin_head;
  u32(head, 0x46546C67); u32(head, 2); u32(head, total);
  u32(head, static_cast<std::uint32_t>(js.size())); u32(head, 0x4E4F534A);
  u32(bin_head, static_cast<std::uint32_t>(bin.size())); u32(bin_head, 0x004E4942);
  // Written in parts: no second copy of the binary chunk in memory (a 1-hour dance: 100 MB).
  write_file_atomic(path, [&](std::ostream& os) {
    os.write(head.data(), static_cast<std::streamsize>(head.size()));
    os.write(js.data(), static_cast<std::streamsize>(js.size()));
    os.write(bin_head.data(), static_cast<std::streamsize>(bin_head.size()));
    os.write(reinterpret_cast<const char*>(bin.data()), static_cast<std::streamsize>(bin.size()));
  });
}

template <typename Source>
void write_gltf_from(const std::filesystem::path& path, const Source& src, const GltfOptions& options) {
  GltfBuilder g;
  const json nodes = skeleton_nodes(options);
  const int body_node = static_cast<int>(nodes.size()) - 1;
  const int ibm_acc = g.add_floats(inverse_bind_matrices(), kNumJoints, "MAT4");
  json skin_joints = json::array();
  for (int j = 0; j < kNumJoints; ++j) skin_joints.push_back(kFirstJointNode + j);
  json primitives = json::array(), animations = json::array();
  primitives.push_back(add_proxy_mesh(g));
  animations.push_back(add_animation(g, src, path));
  json doc = {
      {"asset", {{"version", "2.0"}, {"generator", "danceformer"}}},
      {"scene", 0},
      {"scenes", {{{"name", "Scene"}, {"nodes", {0, body_node}}}}},
      {"nodes", nodes},
      {"skins", {{{"name", "SMPL"}, {"joints", skin_joints}, {"inverseBindMatrices", ibm_acc},
                  {"skeleton", kFirstJointNode}}}},
      {"meshes", {{{"name", "Body"}, {"primitives", primitives}}}},
      {"animations", animations},
      {"bufferViews", g.views()},
      {"accessors", g.accessors()},
  };
  write_document(path, doc, g.bin());
}

}  // namespace

void write_gltf(const std::filesystem::path& path, const motion::Keyframes& keyframes_in,
                const GltfOptions& options) {
  options.validate();
  check_gltf_path(path);
  keyframes_in.validate(path.string());
  // A CUBICSPLINE sampler needs at least two keys (glTF 2.0 §3.11): a one-key cubic track is
  // written as its LINEAR equivalent. Copied only then (a 1-hour dance's keys: 216 MB).
  auto one_key_cubic = [](const auto& tr) { return tr.interpolation == Interpolation::kCubicSpline && tr.num_keys() < 2; };
  bool demote_any = one_key_cubic(keyframes_in.root_translation_m);
  for (const auto& r : keyframes_in.rotations) demote_any |= one_key_cubic(r);
  std::optional<motion::Keyframes> demoted;
  if (demote_any) {
    demoted = keyframes_in;
    auto demote = [&](auto& tr) {
      if (one_key_cubic(tr)) {
        tr.values = {tr.values[1]};
        tr.interpolation = Interpolation::kLinear;
      }
    };
    demote(demoted->root_translation_m);
    for (auto& r : demoted->rotations) demote(r);
  }
  const motion::Keyframes& keyframes = demoted ? *demoted : keyframes_in;

  KeyframeSource src{keyframes};
  write_gltf_from(path, src, options);
}

void write_gltf(const std::filesystem::path& path, const motion::MotionClip& clip, const GltfOptions& options) {
  options.validate();
  check_gltf_path(path);
  clip.validate(path.string());
  ClipSource src{clip};
  write_gltf_from(path, src, options);
}

}  // namespace df::io

// glTF 2.0 reader (tinygltf's loader): the nodes named as SMPL joints, the first animation's
// rotation channels on them and the pelvis's translation channel, sampled per glTF 2.0
// Appendix C (LINEAR: lerp / slerp; STEP; CUBICSPLINE: Hermite with tangents x key interval).
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#define TINYGLTF_NO_INCLUDE_JSON
#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"

namespace df::io {

using motion::kNumJoints;
using motion::Quat;
using motion::Vec3;

namespace {

// A channel's keys and values as doubles (values: 3 or 4 per element, 3 elements per key for
// CUBICSPLINE: in-tangent, value, out-tangent).
struct Sampler {
  std::string interpolation;
  std::vector<double> times;
  std::vector<std::vector<double>> values;
};

std::vector<std::vector<double>> read_accessor(const tinygltf::Model& m, int index, int comps,
                                               const std::string& src) {
  if (index < 0 || index >= static_cast<int>(m.accessors.size())) throw input_error(src, ": bad accessor index ", index);
  const auto& a = m.accessors[index];
  const int n_comp = tinygltf::GetNumComponentsInType(a.type);
  if (n_comp != comps) throw input_error(src, ": accessor ", index, " has ", n_comp, " components, expected ", comps);
  if (a.bufferView < 0 || a.bufferView >= static_cast<int>(m.bufferViews.size())) {
    throw input_error(src, ": accessor ", index, " has no buffer view (sparse accessors are not read)");
  }
  const auto& v = m.bufferViews[a.bufferView];
  if (v.buffer < 0 || v.buffer >= static_cast<int>(m.buffers.size())) throw input_error(src, ": bad buffer index");
  const auto& buf = m.buffers[v.buffer].data;
  const int csize = tinygltf::GetComponentSizeInBytes(a.componentType);
  if (csize <= 0) throw input_error(src, ": accessor ", index, " has an unknown component type");
  const size_t stride = v.byteStride ? v.byteStride : static_cast<size_t>(csize) * comps;
  const size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && (start + (a.count - 1) * stride + static_cast<size_t>(csize) * comps > buf.size() ||
                      a.byteOffset + (a.count - 1) * stride + static_cast<size_t>(csize) * comps > v.byteLength)) {
    throw input_error(src, ": accessor ", index, " runs past the end of its buffer");
  }
  std::vector<std::vector<double>> out(a.count, std::vector<double>(comps));
  for (size_t i = 0; i < a.count; ++i) {
    const unsigned char* p = buf.data() + start + i * stride;
    for (int c = 0; c < comps; ++c) {
      const unsigned char* q = p + c * csize;
      double x = 0;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: { float f; std::memcpy(&f, q, 4); x = f; break; }
        case TINYGLTF_COMPONENT_TYPE_BYTE: { std::int8_t s; std::memcpy(&s, q, 1); x = a.normalized ? std::max(s / 127.0, -1.0) : s; break; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: x = a.normalized ? *q / 255.0 : *q; break;
        case TINYGLTF_COMPONENT_TYPE_SHORT: { std::int16_t s; std::memcpy(&s, q, 2); x = a.normalized ? std::max(s / 32767.0, -1.0) : s; break; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { std::uint16_t s; std::memcpy(&s, q, 2); x = a.normalized ? s / 65535.0 : s; break; }
        default: throw input_error(src, ": accessor ", index, " has an unsupported component type");
      }
      if (!std::isfinite(x)) throw input_error(src, ": accessor ", index, " holds a non-finite value");
      out[i][c] = x;
    }
  }
  return out;
}

// Value of a sampler at time t (clamped to its keys). ref: glTF 2.0 Appendix C.
std::vector<double> evaluate(const Sampler& s, double t, bool is_rotation) {
  const auto& T = s.times;
  const bool cubic = s.interpolation == "CUBICSPLINE";
  auto val = [&](size_t k) { return s.values[cubic ? 3 * k + 1 : k]; };
  if (t <= T.front()) return val(0);
  if (t >= T.back()) return val(T.size() - 1);
  const size_t k = std::upper_bound(T.begin(), T.end(), t) - T.begin() - 1;
  const double td = T[k + 1] - T[k];
  const double u = (t - T[k]) / td;
  std::vector<double> out(val(k).size());
  if (s.interpolation == "STEP") return val(k);
  if (cubic) {
    const auto& v0 = s.values[3 * k + 1];
    const auto& b0 = s.values[3 * k + 2];
    const auto& v1 = s.values[3 * (k + 1) + 1];
    const auto& a1 = s.values[3 * (k + 1)];
    const double u2 = u * u, u3 = u2 * u;
    for (size_t c = 0; c < out.size(); ++c) {
      out[c] = (2 * u3 - 3 * u2 + 1) * v0[c] + td * (u3 - 2 * u2 + u) * b0[c] +
               (-2 * u3 + 3 * u2) * v1[c] + td * (u3 - u2) * a1[c];
    }
    return out;  // rotations are normalised by the caller
  }
  const auto v0 = val(k), v1 = val(k + 1);
  if (is_rotation) {
    const Quat q = motion::slerp(Quat{v0[0], v0[1], v0[2], v0[3]}, Quat{v1[0], v1[1], v1[2], v1[3]}, u);
    return {q.x, q.y, q.z, q.w};
  }
  for (size_t c = 0; c < out.size(); ++c) out[c] = v0[c] + (v1[c] - v0[c]) * u;
  return out;
}

tinygltf::Model load_model(const std::filesystem::path& path) {
  const std::string src = path.string();
  const auto bytes = read_file_bytes(path, 1ull << 31);
  if (bytes.empty()) throw input_error(src, ": the file is empty");
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = path.parent_path().string();
  bool ok;
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0) {
    ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), static_cast<unsigned>(bytes.size()), base_dir);
  } else {
    ok = loader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                    static_cast<unsigned>(bytes.size()), base_dir);
  }
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    throw input_error(src, ": not a readable glTF 2.0 file: ", err.empty() ? "unknown error" : err);
  }
  return model;
}

// The node of each SMPL joint. Written with --rig: the rig most node names belong to
// (motion::detect_rig) names the joints.
std::array<int, kNumJoints> joint_nodes(const tinygltf::Model& model, const std::string& src) {
  const auto& sk = motion::smpl_skeleton();
  std::array<int, kNumJoints> node_of{};
  node_of.fill(-1);
  std::vector<std::string> names;
  int known = 0;
  for (const auto& node : model.nodes) {
    names.push_back(node.name);
    known += sk.find(node.name).has_value();
  }
  const std::optional<motion::Rig> rig = motion::detect_rig(names, known);
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    std::optional<int> j = rig ? motion::find_rig_joint(model.nodes[n].name, *rig) : std::nullopt;
    if (!j) j = sk.find(model.nodes[n].name);
    if (j) {
      if (node_of[*j] >= 0) throw input_error(src, ": two nodes are named ", sk.names[*j]);
      node_of[*j] = static_cast<int>(n);
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    if (node_of[j] < 0) throw input_error(src, ": no node named ", sk.names[j], " (not an SMPL glTF)");
  }
  return node_of;
}

// The animation's samplers, their key times checked increasing and their outputs counted.
std::vector<Sampler> read_samplers(const tinygltf::Model& model, const tinygltf::Animation& anim,
                                   const std::string& src) {
  std::vector<Sampler> samplers(anim.samplers.size());
  for (size_t s = 0; s < anim.samplers.size(); ++s) {
    const auto& as = anim.samplers[s];
    Sampler& S = samplers[s];
    S.interpolation = as.interpolation.empty() ? "LINEAR" : as.interpolation;
    for (const auto& t : read_accessor(model, as.input, 1, src)) S.times.push_back(t[0]);
    if (S.times.empty()) throw input_error(src, ": sampler ", s, " has no keys");
    for (size_t k = 1; k < S.times.size(); ++k) {
      if (!(S.times[k] > S.times[k - 1])) throw input_error(src, ": sampler ", s, " key times are not increasing");
    }
    if (as.output < 0 || as.output >= static_cast<int>(model.accessors.size())) {
      throw input_error(src, ": sampler ", s, " has a bad output accessor");
    }
    const auto& out_acc = model.accessors[as.output];
    const int comps = tinygltf::GetNumComponentsInType(out_acc.type);
    S.values = read_accessor(model, as.output, comps, src);
    const size_t per = S.interpolation == "CUBICSPLINE" ? 3 : 1;
    if (S.values.size() != per * S.times.size()) {
      throw input_error(src, ": sampler ", s, " has ", S.values.size(), " outputs for ", S.times.size(), " keys");
    }
  }
  return samplers;
}

// The frame rate: the keys' rate when every key lies on a uniform grid, else (the curves of
// `generate --no-cleanup`: a key per knot) 60 fps, generate's default.
double frame_rate_of(const std::set<double>& all_times) {
  double fps = 60.0;
  if (all_times.size() >= 2) {
    const double t0 = *all_times.begin(), t1 = *all_times.rbegin();
    const double dt = (t1 - t0) / (all_times.size() - 1);
    bool uniform = true;
    size_t i = 0;
    for (double t : all_times) {
      // Key times are float32: one unit in the last place is 2^-23 |t| (1.5e-5 s at 3 minutes,
      // more than 1e-6 s), and the grid's end point carries it too; allow two.
      if (std::abs(t - (t0 + dt * i++)) > 1e-4 * dt + 1e-6 + 2.4e-7 * std::abs(t)) { uniform = false; break; }
    }
    if (uniform) {
      fps = 1.0 / dt;
      if (std::abs(fps - std::round(fps)) < 1e-3) fps = std::round(fps);
    }
  }
  return fps;
}

Quat node_rotation(const tinygltf::Node& node) {
  const auto& r = node.rotation;
  return r.size() == 4 ? motion::normalized(Quat{r[0], r[1], r[2], r[3]}) : Quat::identity();
}
Vec3 node_translation(const tinygltf::Node& node) {
  const auto& t = node.translation;
  return t.size() == 3 ? Vec3{t[0], t[1], t[2]} : Vec3{};
}

// The transform of the pelvis's ancestors that are not joints (e.g. "Armature"): they must be
// translations / rotations, and are folded into the root.
struct ParentTransform {
  Quat rotation = Quat::identity();
  Vec3 position_m{};
};

ParentTransform pelvis_parent_transform(const tinygltf::Model& model, int pelvis_node, const std::string& src) {
  ParentTransform p;
  std::vector<int> parent(model.nodes.size(), -1);
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    for (int c : model.nodes[n].children) {
      if (c >= 0 && c < static_cast<int>(parent.size())) parent[c] = static_cast<int>(n);
    }
  }
  std::vector<int> chain;
  for (int a = parent[pelvis_node]; a >= 0 && chain.size() < model.nodes.size(); a = parent[a]) chain.push_back(a);
  for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
    const auto& nd = model.nodes[*it];
    if (!nd.matrix.empty() || (nd.scale.size() == 3 && (nd.scale[0] != 1 || nd.scale[1] != 1 || nd.scale[2] != 1))) {
      throw input_error(src, ": node \"", nd.name, "\" above the pelvis has a matrix or scale (not supported)");
    }
    p.position_m = p.position_m + motion::rotate(p.rotation, node_translation(nd));
    p.rotation = p.rotation * node_rotation(nd);
  }
  return p;
}

}  // namespace

motion::MotionClip read_gltf(const std::filesystem::path& path) {
  const std::string src = path.string();
  const auto& sk = motion::smpl_skeleton();
  const tinygltf::Model model = load_model(path);
  const std::array<int, kNumJoints> node_of = joint_nodes(model, src);
  if (model.animations.empty()) throw input_error(src, ": the file has no animation");
  const auto& anim = model.animations[0];
  std::array<int, kNumJoints> rot_sampler{};
  rot_sampler.fill(-1);
  int trans_sampler = -1;
  for (const auto& ch : anim.channels) {
    for (int j = 0; j < kNumJoints; ++j) {
      if (ch.target_node != node_of[j]) continue;
      if (ch.target_path == "rotation") rot_sampler[j] = ch.sampler;
      if (ch.target_path == "translation" && j == 0) trans_sampler = ch.sampler;
    }
  }
  const std::vector<Sampler> samplers = read_samplers(model, anim, src);
  double t_end = 0;
  for (const Sampler& S : samplers) t_end = std::max(t_end, S.times.back());
  std::set<double> all_times;
  auto check = [&](int s, int comps, const char* what) {
    if (s < 0) return;
    if (s >= static_cast<int>(samplers.size())) throw input_error(src, ": bad sampler index ", s);
    if (samplers[s].values.empty() || static_cast<int>(samplers[s].values[0].size()) != comps) {
      throw input_error(src, ": the ", what, " sampler has the wrong output type");
    }
    all_times.insert(samplers[s].times.begin(), samplers[s].times.end());
  };
  check(trans_sampler, 3, "translation");
  for (int j = 0; j < kNumJoints; ++j) check(rot_sampler[j], 4, "rotation");
  if (all_times.empty()) throw input_error(src, ": the animation does not animate the SMPL joints");
  const double fps = frame_rate_of(all_times);
  const ParentTransform parent = pelvis_parent_transform(model, node_of[0], src);

  // Key times are float32: the last key of a long 60 fps clip lies a few 1e-5 frames below its
  // frame (479 / 60 s is stored as 7.98333311 s); a thousandth of a frame keeps that frame.
  const int n_frames = static_cast<int>(std::floor(t_end * fps + 1e-3)) + 1;
  if (n_frames > 100'000'000 / kNumJoints) throw input_error(src, ": the animation is too long");
  motion::MotionClip clip;
  clip.fps = fps;
  clip.frames.resize(n_frames);
  for (int f = 0; f < n_frames; ++f) {
    const double t = f / fps;
    auto& pose = clip.frames[f];
    Vec3 root = node_translation(model.nodes[node_of[0]]);
    if (trans_sampler >= 0) {
      const auto v = evaluate(samplers[trans_sampler], t, false);
      root = {v[0], v[1], v[2]};
    }
    pose.root_translation_m = parent.position_m + motion::rotate(parent.rotation, root);
    for (int j = 0; j < kNumJoints; ++j) {
      Quat q = node_rotation(model.nodes[node_of[j]]);
      if (rot_sampler[j] >= 0) {
        const auto v = evaluate(samplers[rot_sampler[j]], t, true);
        q = Quat{v[0], v[1], v[2], v[3]};
        if (motion::norm(q) < 1e-9) throw input_error(src, ": joint ", sk.names[j], " rotation is zero at ", t, " s");
        q = motion::normalized(q);
      }
      pose.local_rotations[j] = j == 0 ? motion::normalized(parent.rotation * q) : q;
    }
  }
  clip.validate(src);
  return clip;
}

}  // namespace df::io

// BVH (../shared/docs/SPECS.md §5): reader for any hierarchy whose joints map to SMPL by name, writer of the
// SMPL hierarchy (centimetres, ZYX Euler channels in degrees, baked at the clip's rate).
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "motion/euler.h"

namespace df::io {

using motion::kNumJoints;
using motion::Quat;
using motion::Vec3;

namespace {

constexpr double kDegToRad = M_PI / 180.0;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// Names other SMPL BVH exporters use (docs/FORMATS.md), beyond the SMPL / smplx names that
// Skeleton::find accepts. ref: ../shared/docs/SPECS.md §5.3 (smpl2bvh names; google-research/mint
// tools/templates/smpl_header.txt).
const std::map<std::string, int>& aliases() {
  static const std::map<std::string, int> m = {
      // smpl2bvh
      {"left_palm", 22}, {"right_palm", 23},
      // mint's smpl_header.txt
      {"hips", 0}, {"lefthip", 1}, {"righthip", 2}, {"waist", 3}, {"leftknee", 4},
      {"rightknee", 5}, {"spine", 6}, {"leftfoot", 7}, {"rightfoot", 8}, {"chest", 9},
      {"lefttoe", 10}, {"righttoe", 11}, {"neck", 12}, {"leftinnershoulder", 13},
      {"rightinnershoulder", 14}, {"head", 15}, {"leftshoulder", 16}, {"rightshoulder", 17},
      {"leftelbow", 18}, {"rightelbow", 19}, {"leftwrist", 20}, {"rightwrist", 21},
      // EDGE's nicknames (../shared/docs/SPECS.md §6.1)
      {"root", 0}, {"lhip", 1}, {"rhip", 2}, {"belly", 3}, {"lknee", 4}, {"rknee", 5},
      {"lankle", 7}, {"rankle", 8}, {"ltoes", 10}, {"rtoes", 11}, {"linshoulder", 13},
      {"rinshoulder", 14}, {"lshoulder", 16}, {"rshoulder", 17}, {"lelbow", 18},
      {"relbow", 19}, {"lwrist", 20}, {"rwrist", 21}, {"lhand", 22}, {"rhand", 23}};
  return m;
}

std::optional<int> smpl_joint_for(const std::string& bvh_name) {
  std::string name = bvh_name;
  if (auto c = name.rfind(':'); c != std::string::npos) name = name.substr(c + 1);  // "rig:Hips"
  if (auto j = motion::smpl_skeleton().find(name)) return j;
  auto it = aliases().find(lower(name));
  if (it != aliases().end()) return it->second;
  return std::nullopt;
}

struct BvhJoint {
  std::string name;
  int parent = -1;
  Vec3 offset;
  // Channel kinds in file order: 0..2 = X/Y/Z position, 3..5 = X/Y/Z rotation.
  std::vector<int> channels;
  int first_channel = 0;  // index of its first value in a frame line
  int smpl = -1;          // mapped SMPL joint
};

class Tokens {
 public:
  Tokens(const std::string& text, const std::string& src) : src_(src) {
    size_t i = 0, line = 1;
    while (i < text.size()) {
      if (text[i] == '\n') ++line;
      if (std::isspace(static_cast<unsigned char>(text[i]))) { ++i; continue; }
      size_t j = i;
      while (j < text.size() && !std::isspace(static_cast<unsigned char>(text[j]))) ++j;
      toks_.emplace_back(text.substr(i, j - i));
      lines_.push_back(line);
      i = j;
    }
  }
  bool done() const { return pos_ >= toks_.size(); }
  const std::string& peek() const {
    if (done()) fail("unexpected end of file (truncated?)");
    return toks_[pos_];
  }
  std::string next() { std::string t = peek(); ++pos_; return t; }
  void expect(const std::string& want) {
    const std::string t = next();
    if (t != want) fail("expected \"" + want + "\", found \"" + t + "\"", pos_ - 1);
  }
  double number() {
    const std::string t = next();
    double v = 0;
    auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v)) {
      fail("expected a number, found \"" + t + "\"", pos_ - 1);
    }
    return v;
  }
  size_t pos() const { return pos_; }
  size_t size() const { return toks_.size(); }
  [[noreturn]] void fail(const std::string& what) const { fail(what, pos_); }
  [[noreturn]] void fail(const std::string& what, size_t at) const {
    const size_t line = lines_.empty() ? 1 : lines_[std::min(at, lines_.size() - 1)];
    throw input_error(src_, ": line ", line, ": ", what);
  }

 private:
  std::string src_;
  std::vector<std::string> toks_;
  std::vector<size_t> lines_;
  size_t pos_ = 0;
};

void parse_joint(Tokens& tk, std::vector<BvhJoint>& joints, int parent, int& n_channels, int depth) {
  if (depth > 256) tk.fail("hierarchy too deep");
  BvhJoint j;
  j.name = tk.next();
  if (j.name == "{" || j.name == "}") tk.fail("a joint has no name");
  j.parent = parent;
  tk.expect("{");
  tk.expect("OFFSET");
  j.offset = {tk.number(), tk.number(), tk.number()};
  if (tk.peek() == "CHANNELS") {
    tk.next();
    const double n = tk.number();
    if (n < 0 || n > 6 || n != std::floor(n)) tk.fail("bad channel count");
    for (int c = 0; c < static_cast<int>(n); ++c) {
      const std::string ch = lower(tk.next());
      static const char* kNames[] = {"xposition", "yposition", "zposition",
                                     "xrotation", "yrotation", "zrotation"};
      const auto* it = std::find(std::begin(kNames), std::end(kNames), ch);
      if (it == std::end(kNames)) tk.fail("unknown channel \"" + ch + "\"", tk.pos() - 1);
      j.channels.push_back(static_cast<int>(it - std::begin(kNames)));
    }
  }
  j.first_channel = n_channels;
  n_channels += static_cast<int>(j.channels.size());
  const int self = static_cast<int>(joints.size());
  joints.push_back(j);
  while (true) {
    const std::string t = tk.next();
    if (t == "}") return;
    if (t == "JOINT") {
      parse_joint(tk, joints, self, n_channels, depth + 1);
    } else if (t == "End") {
      tk.expect("Site");
      tk.expect("{");
      tk.expect("OFFSET");
      tk.number(); tk.number(); tk.number();
      tk.expect("}");
    } else {
      tk.fail("broken hierarchy: expected JOINT, End Site or \"}\" in joint \"" + j.name +
              "\", found \"" + t + "\"", tk.pos() - 1);
    }
  }
}

// HIERARCHY and the MOTION header, the tokens left at the first frame value.
struct BvhHeader {
  std::vector<BvhJoint> joints;
  int n_channels = 0;
  size_t n_frames = 0;
  double frame_time_s = 0;
};

BvhHeader parse_header(Tokens& tk, const std::string& source) {
  if (tk.done()) throw input_error(source, ": the file is empty");
  BvhHeader h;
  tk.expect("HIERARCHY");
  tk.expect("ROOT");
  parse_joint(tk, h.joints, -1, h.n_channels, 0);
  if (tk.peek() == "ROOT") tk.fail("several ROOT joints are not supported");
  tk.expect("MOTION");
  tk.expect("Frames:");
  const double n_frames_d = tk.number();
  tk.expect("Frame");
  tk.expect("Time:");
  h.frame_time_s = tk.number();
  if (n_frames_d < 1 || n_frames_d != std::floor(n_frames_d) || n_frames_d > 1e8) {
    tk.fail("\"Frames:\" must be a positive integer");
  }
  if (!(h.frame_time_s > 0) || h.frame_time_s > 10) tk.fail("\"Frame Time:\" must be in (0, 10] seconds");
  h.n_frames = static_cast<size_t>(n_frames_d);
  const size_t have = tk.size() - tk.pos();
  if (have < h.n_frames * h.n_channels) {
    throw input_error(source, ": truncated motion: ", h.n_frames, " frames of ", h.n_channels,
                      " channels need ", h.n_frames * h.n_channels, " values, the file has ", have);
  }
  if (have > h.n_frames * h.n_channels) {
    throw input_error(source, ": ", have - h.n_frames * h.n_channels,
                      " values after the last frame (\"Frames:\" or the channel counts are wrong)");
  }
  return h;
}

// The file joint of each SMPL joint (-1: absent); sets BvhJoint::smpl. A file written with --rig
// (Mixamo, Unreal, Unity names) is read by that rig's names when more of its joints carry them
// than the SMPL names and aliases; they clash otherwise (Mixamo's and Unity's "LeftShoulder" is
// the collar, mint's "leftshoulder" the shoulder).
std::array<int, kNumJoints> map_to_smpl(std::vector<BvhJoint>& joints, const std::string& source) {
  const auto& sk = motion::smpl_skeleton();
  std::vector<std::string> names;
  int known = 0;
  for (const auto& J : joints) {
    names.push_back(J.name);
    known += smpl_joint_for(J.name).has_value();
  }
  const std::optional<motion::Rig> rig = motion::detect_rig(names, known);
  std::array<int, kNumJoints> bvh_of{};
  bvh_of.fill(-1);
  for (size_t b = 0; b < joints.size(); ++b) {
    std::optional<int> j = rig ? motion::find_rig_joint(joints[b].name, *rig) : std::nullopt;
    if (!j) j = smpl_joint_for(joints[b].name);
    if (!j) {
      throw input_error(source, ": unknown joint name \"", joints[b].name,
                        "\" (no SMPL joint of that name; docs/FORMATS.md lists the names read)");
    }
    if (bvh_of[*j] >= 0) {
      throw input_error(source, ": joints \"", joints[bvh_of[*j]].name, "\" and \"", joints[b].name,
                        "\" both map to SMPL joint ", sk.names[*j]);
    }
    bvh_of[*j] = static_cast<int>(b);
    joints[b].smpl = *j;
  }
  if (bvh_of[0] < 0) throw input_error(source, ": no joint maps to the SMPL root (Pelvis / Hips)");
  return bvh_of;
}

// Throws unless the file's hierarchy agrees with SMPL's: the pelvis is the root and each joint's
// parent in the file is an SMPL ancestor (joints absent from the file are skipped).
void check_hierarchy(const std::vector<BvhJoint>& joints, const std::array<int, kNumJoints>& bvh_of,
                     const std::string& source) {
  const auto& sk = motion::smpl_skeleton();
  for (size_t b = 0; b < joints.size(); ++b) {
    const int j = joints[b].smpl;
    const int bp = joints[b].parent;
    if (j == 0) {
      if (bp >= 0) throw input_error(source, ": broken hierarchy: the pelvis \"", joints[b].name, "\" is not the root");
      continue;
    }
    const int pj = bp >= 0 ? joints[bp].smpl : -1;
    bool ok = false;
    for (int a = sk.parents[j]; a >= 0; a = sk.parents[a]) {
      if (a == pj) { ok = true; break; }
      if (bvh_of[a] >= 0) break;  // a present SMPL ancestor was skipped
    }
    if (!ok) {
      throw input_error(source, ": broken hierarchy: joint \"", joints[b].name, "\" is under \"",
                        bp >= 0 ? joints[bp].name : std::string("(none)"), "\" but SMPL puts ",
                        sk.names[j], " under ", sk.names[sk.parents[j]]);
    }
  }
}

// Metres per file unit from the size of the rest skeleton: a body spans about 1 m, 100 cm or
// 1000 mm.
double unit_scale(const std::vector<BvhJoint>& joints) {
  std::vector<Vec3> rest(joints.size());
  double extent = 0;
  for (size_t b = 0; b < joints.size(); ++b) {
    rest[b] = joints[b].parent >= 0 ? rest[joints[b].parent] + joints[b].offset : Vec3{};
    extent = std::max(extent, motion::norm(rest[b]));
  }
  return extent < 5 ? 1.0 : extent < 500 ? 0.01 : 0.001;
}

// One frame line's joint transforms in the file's hierarchy (world_rot, world_pos: per file
// joint, file units).
void frame_transforms(const std::vector<BvhJoint>& joints, const std::vector<double>& values,
                      std::vector<Quat>& world_rot, std::vector<Vec3>& world_pos) {
  for (size_t b = 0; b < joints.size(); ++b) {
    const BvhJoint& J = joints[b];
    Vec3 local_pos = J.offset;
    Quat local_rot = Quat::identity();
    for (size_t c = 0; c < J.channels.size(); ++c) {
      const double v = values[J.first_channel + c];
      const int kind = J.channels[c];
      if (kind < 3) {
        // ref: orangeduck/Motion-Matching resources/bvh.py: position channels replace the
        // offset's components (../shared/docs/SPECS.md §5.2).
        (kind == 0 ? local_pos.x : kind == 1 ? local_pos.y : local_pos.z) = v;
      } else {
        Vec3 axis{};
        (kind == 3 ? axis.x : kind == 4 ? axis.y : axis.z) = 1;
        // ref: ../shared/docs/SPECS.md §5.2: R = R_r1 * R_r2 * R_r3 in the listed order, degrees.
        local_rot = local_rot * motion::from_axis_angle(axis, v * kDegToRad);
      }
    }
    if (J.parent < 0) {
      world_rot[b] = local_rot;
      world_pos[b] = local_pos;
    } else {
      world_rot[b] = world_rot[J.parent] * local_rot;
      world_pos[b] = world_pos[J.parent] + motion::rotate(world_rot[J.parent], local_pos);
    }
  }
}

}  // namespace

motion::MotionClip parse_bvh(const std::string& text, const std::string& source) {
  const auto& sk = motion::smpl_skeleton();
  Tokens tk(text, source);
  BvhHeader h = parse_header(tk, source);
  std::vector<BvhJoint>& joints = h.joints;
  const std::array<int, kNumJoints> bvh_of = map_to_smpl(joints, source);
  check_hierarchy(joints, bvh_of, source);
  const double scale = unit_scale(joints);

  motion::MotionClip clip;
  const double fps = 1.0 / h.frame_time_s;
  // Frame times are often printed with 6 decimals (0.033333): round to an integer rate within
  // 1e-4 relative (29.97 stays 29.97).
  clip.fps = std::abs(fps - std::round(fps)) < 1e-4 * fps ? std::round(fps) : fps;
  clip.frames.resize(h.n_frames);
  std::vector<double> values(h.n_channels);
  std::vector<Quat> world_rot(joints.size());
  std::vector<Vec3> world_pos(joints.size());
  for (size_t t = 0; t < h.n_frames; ++t) {
    for (int c = 0; c < h.n_channels; ++c) values[c] = tk.number();
    frame_transforms(joints, values, world_rot, world_pos);
    motion::PerJoint<Quat> world{};
    for (int j = 0; j < kNumJoints; ++j) {
      // An SMPL joint absent from the file keeps its parent's world rotation (identity local).
      world[j] = bvh_of[j] >= 0 ? motion::normalized(world_rot[bvh_of[j]])
                                : (j == 0 ? Quat::identity() : world[sk.parents[j]]);
    }
    clip.frames[t].local_rotations = motion::world_to_local(sk, world);
    clip.frames[t].root_translation_m = world_pos[bvh_of[0]] * scale;
  }
  clip.validate(source);
  return clip;
}

motion::MotionClip read_bvh(const std::filesystem::path& path) {
  return parse_bvh(read_file_text(path, 1ull << 31), path.string());
}

std::string bvh_text(const motion::MotionClip& clip, const BvhOptions& options) {
  options.validate();
  const auto& sk = motion::smpl_skeleton();
  constexpr double kCm = 100.0;  // the file is in centimetres
  std::vector<std::vector<int>> children(kNumJoints);
  for (int j = 1; j < kNumJoints; ++j) children[sk.parents[j]].push_back(j);
  std::string out = "HIERARCHY\n";
  char buf[256];
  std::vector<int> order;  // depth-first, the channel order of the frame lines
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const std::string ind(2 * depth, ' ');
    order.push_back(j);
    const Vec3 o = sk.rest_offsets_m[j] * kCm;
    out += ind + (j == 0 ? "ROOT " : "JOINT ") + std::string(motion::joint_name(j, options.rig)) + "\n" + ind + "{\n";
    std::snprintf(buf, sizeof buf, "%s  OFFSET %.6f %.6f %.6f\n", ind.c_str(), o.x, o.y, o.z);
    out += buf;
    out += ind + (j == 0 ? "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
                         : "  CHANNELS 3 Zrotation Yrotation Xrotation\n");
    for (int c : children[j]) emit(c, depth + 1);
    if (children[j].empty()) {
      // The end site continues the joint's bone by half its length (a visible tip).
      const Vec3 e = o * 0.5;
      std::snprintf(buf, sizeof buf, "%s  End Site\n%s  {\n%s    OFFSET %.6f %.6f %.6f\n%s  }\n",
                    ind.c_str(), ind.c_str(), ind.c_str(), e.x, e.y, e.z, ind.c_str());
      out += buf;
    }
    out += ind + "}\n";
  };
  emit(0, 0);
  out += "MOTION\n";
  std::snprintf(buf, sizeof buf, "Frames: %d\nFrame Time: %.12g\n", clip.num_frames(), 1.0 / clip.fps);
  out += buf;
  const motion::EulerOrder zyx = {2, 1, 0};
  out.reserve(out.size() + clip.frames.size() * (kNumJoints * 3 + 3) * 12);
  for (const auto& f : clip.frames) {
    const Vec3 p = f.root_translation_m * kCm;
    std::snprintf(buf, sizeof buf, "%.6f %.6f %.6f", p.x, p.y, p.z);
    out += buf;
    for (int j : order) {
      const auto a = motion::to_euler(f.local_rotations[j], zyx);
      std::snprintf(buf, sizeof buf, " %.6f %.6f %.6f", a[0] / kDegToRad, a[1] / kDegToRad,
                    a[2] / kDegToRad);
      out += buf;
    }
    out += '\n';
  }
  return out;
}

void write_bvh(const std::filesystem::path& path, const motion::MotionClip& clip,
               const BvhOptions& options) {
  write_file_atomic(path, bvh_text(clip, options));
}

}  // namespace df::io

// FBX 7.4 binary writer: the SMPL skeleton as Model LimbNodes under a "Null" root, the proxy
// figure (io/proxy_mesh.h) skinned to it by a Cluster per joint, and one animation take
// (docs/FORMATS.md "FBX").
//
// The binary format, as its public descriptions give it (refs: Blender's FBX add-on,
// io_scene_fbx/parse_fbx.py (the reader) and encode_bin.py / export_fbx_bin.py (the writer),
// shipped by Debian's blender package under /usr/share/blender/scripts/addons/io_scene_fbx/;
// the Blender developer blog's "FBX binary file format specification", 2013):
//  - header: "Kaydara FBX Binary  \x00\x1a\x00" (23 bytes), then the version, uint32 7400;
//  - a node record: uint32 end offset (absolute, from the start of the file), uint32 property
//    count, uint32 property-list length in bytes, uint8 name length, the name, the properties,
//    the nested records, and, when there are nested records (or no properties), a 13-byte
//    all-zero null record closing the nested list; the top-level list ends with one too;
//  - a property: a type code, then the value: Y int16, C bool (1 byte), I int32, F float,
//    D double, L int64 (little-endian), S string / R raw bytes (uint32 length + bytes), and the
//    arrays f float, d double, l int64, i int32, b bool: uint32 count, uint32 encoding
//    (0 raw, 1 zlib deflate), uint32 byte length, the bytes;
//  - the footer: a 16-byte footer id, 4 zero bytes, zero padding to a 16-byte boundary (a full
//    16 when already aligned), the version again, 120 zero bytes and a 16-byte magic.
//  - FileId / CreationTime: the fixed pair Blender writes (readers check them against each
//    other), so that our output is byte-for-byte reproducible.
// Object names are "Name\x00\x01Class"; object ids are int64, 0 is the scene root.
// Animation: AnimationStack <- AnimationLayer <- AnimationCurveNode ("Lcl Rotation" /
// "Lcl Translation", channels d|X d|Y d|Z) <- AnimationCurve (KeyTime in FBX ticks,
// 46186158000 per second, KeyValueFloat, KeyAttrFlags 0x4 = linear interpolation).
// Conventions out of ours: y up, front +z, centimetres (UnitScaleFactor 1: one unit = 1 cm, the
// FBX default that Maya, Unity and Unreal take as it is, and that Blender's importer scales by
// 0.01 into metres); Lcl Rotation as Euler XYZ degrees, R = Rz * Ry * Rx (RotationOrder 0).
#include <zlib.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <string>
#include <string_view>
#include <vector>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/proxy_mesh.h"
#include "motion/euler.h"
#include "motion/skeleton.h"

namespace df::io {

using motion::kNumJoints;
using motion::Vec3;

namespace {

constexpr std::uint32_t kFbxVersion = 7400;
constexpr std::int64_t kTicksPerSecond = 46186158000;
constexpr double kCm = 100.0;
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr std::size_t kNullRecord = 13;  // 3 x uint32 + the name length byte, all zero (7.4)
constexpr char kMagic[] = "Kaydara FBX Binary  \x00\x1a";  // + its terminating \0 = 23 bytes
constexpr std::uint8_t kFileId[16] = {0x28, 0xb3, 0x2a, 0xeb, 0xb6, 0x24, 0xcc, 0xc2,
                                      0xbf, 0xc8, 0xb0, 0x2a, 0xa9, 0x2b, 0xfc, 0xf1};
constexpr char kCreationTime[] = "1970-01-01 10:00:00:000";
constexpr std::uint8_t kFooterId[16] = {0xfa, 0xbc, 0xab, 0x09, 0xd0, 0xc8, 0xd4, 0x66,
                                        0xb1, 0x76, 0xfb, 0x83, 0x1c, 0xf7, 0x26, 0x7e};
constexpr std::uint8_t kFooterMagic[16] = {0xf8, 0x5a, 0x8c, 0x6a, 0xde, 0xf5, 0xd9, 0x7e,
                                           0xec, 0xe9, 0x0c, 0xe3, 0x75, 0x8f, 0x29, 0x0b};

// One node record; properties are kept encoded, nested records as children. Offsets are only
// known when the whole tree is laid out, so the tree is built first and serialised at the end.
struct Node {
  std::string name;
  std::string props;  // encoded properties
  std::uint32_t num_props = 0;
  std::deque<Node> children;  // a deque: references to added children stay valid

  explicit Node(std::string_view n) : name(n) {}

  template <typename T>
  void put(char code, T v) {
    props += code;
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // little-endian hosts (x86-64, arm64)
    props.append(b, sizeof(T));
    ++num_props;
  }
  Node& i32(std::int32_t v) { put('I', v); return *this; }
  Node& i64(std::int64_t v) { put('L', v); return *this; }
  Node& f64(double v) { put('D', v); return *this; }
  Node& str(std::string_view s, char code = 'S') {
    props += code;
    put_u32(static_cast<std::uint32_t>(s.size()));
    props.append(s);
    ++num_props;
    return *this;
  }
  Node& raw(const void* data, std::size_t n) { return str({static_cast<const char*>(data), n}, 'R'); }
  // An array property, deflated when that is smaller.
  Node& array(char code, const void* data, std::uint32_t count, std::size_t elem_bytes, int level) {
    const std::size_t bytes = count * elem_bytes;
    std::string z;
    if (bytes >= 128) {
      uLongf zlen = compressBound(static_cast<uLong>(bytes));
      z.resize(zlen);
      if (compress2(reinterpret_cast<Bytef*>(z.data()), &zlen, static_cast<const Bytef*>(data),
                    static_cast<uLong>(bytes), level) != Z_OK)
        throw internal_error("fbx writer: zlib compress2 failed");
      z.resize(zlen);
    }
    return encoded_array(code, count, bytes, z, data);
  }
  Node& encoded_array(char code, std::uint32_t count, std::size_t bytes, const std::string& z,
                      const void* data) {
    props += code;
    put_u32(count);
    const bool deflated = !z.empty() && z.size() < bytes;
    put_u32(deflated ? 1 : 0);
    put_u32(static_cast<std::uint32_t>(deflated ? z.size() : bytes));
    if (deflated)
      props.append(z);
    else
      props.append(static_cast<const char*>(data), bytes);
    ++num_props;
    return *this;
  }
  Node& add(std::string_view n) { return children.emplace_back(n); }

  // Bytes of the record, nested records and null record included.
  std::size_t size() const {
    std::size_t s = 13 + name.size() + props.size();
    for (const auto& c : children) s += c.size();
    if (!children.empty() || num_props == 0) s += kNullRecord;
    return s;
  }
  void write(std::string& out) const {
    const std::size_t end = out.size() + size();  // < 4 GiB: checked for the whole file first
    append_u32(out, static_cast<std::uint32_t>(end));
    append_u32(out, num_props);
    append_u32(out, static_cast<std::uint32_t>(props.size()));
    out += static_cast<char>(name.size());
    out += name;
    out += props;
    for (const auto& c : children) c.write(out);
    if (!children.empty() || num_props == 0) out.append(kNullRecord, '\0');
  }
  static void append_u32(std::string& out, std::uint32_t v) {
    char b[4];
    std::memcpy(b, &v, 4);
    out.append(b, 4);
  }

 private:
  void put_u32(std::uint32_t v) { append_u32(props, v); }
};

std::string name_class(std::string_view name, std::string_view cls) {
  std::string s(name);
  s += '\x00';
  s += '\x01';
  s += cls;
  return s;
}

// Properties70 entries: P "name", "type", "label", "flags", values...
Node& prop(Node& p70, std::string_view name, std::string_view type, std::string_view label,
           std::string_view flags = "") {
  return p70.add("P").str(name).str(type).str(label).str(flags);
}
void prop_int(Node& p, std::string_view n, int v) { prop(p, n, "int", "Integer").i32(v); }
void prop_double(Node& p, std::string_view n, double v) { prop(p, n, "double", "Number").f64(v); }
void prop_enum(Node& p, std::string_view n, int v) { prop(p, n, "enum", "", "").i32(v); }
void prop_time(Node& p, std::string_view n, std::int64_t v) { prop(p, n, "KTime", "Time").i64(v); }
void prop_vec(Node& p, std::string_view n, const Vec3& v) {
  prop(p, n, n, "", "A").f64(v.x).f64(v.y).f64(v.z);
}

// FBX TimeMode of a frame rate (the FBX SDK's EMode), 14 = custom (CustomFrameRate).
int time_mode(double fps) {
  struct Mode { double fps; int mode; };
  static constexpr Mode kModes[] = {{120, 1}, {100, 2}, {60, 3}, {50, 4}, {48, 5}, {30, 6},
                                    {25, 10}, {24, 11}, {96, 15}, {72, 16}};
  for (const auto& m : kModes)
    if (std::abs(fps - m.fps) < 1e-9) return m.mode;
  return 14;
}

std::int64_t ticks(double seconds) { return std::llround(seconds * static_cast<double>(kTicksPerSecond)); }

}  // namespace

std::vector<std::array<double, 3>> fbx_euler_degrees(const motion::MotionClip& clip, int joint) {
  const motion::EulerOrder zyx = {2, 1, 0};  // FBX eEulerXYZ: R = Rz * Ry * Rx
  std::vector<std::array<double, 3>> out(clip.frames.size());
  for (std::size_t t = 0; t < clip.frames.size(); ++t) {
    const auto a = motion::to_euler(clip.frames[t].local_rotations[joint], zyx);
    std::array<double, 3> xyz = {a[2] * kRadToDeg, a[1] * kRadToDeg, a[0] * kRadToDeg};
    if (t > 0) {
      // Unwrap: the same rotation, each angle moved by whole turns to within 180 degrees of the
      // previous key (the linear interpolation between keys then takes the short way round).
      // The alternative triple (x + 180, 180 - y, z + 180) is taken when it is closer still.
      const auto& prev = out[t - 1];
      auto unwrap = [&](std::array<double, 3> e) {
        for (int c = 0; c < 3; ++c) e[c] -= 360.0 * std::round((e[c] - prev[c]) / 360.0);
        return e;
      };
      auto dist = [&](const std::array<double, 3>& e) {
        return std::abs(e[0] - prev[0]) + std::abs(e[1] - prev[1]) + std::abs(e[2] - prev[2]);
      };
      const auto e1 = unwrap(xyz);
      const auto e2 = unwrap({xyz[0] + 180.0, 180.0 - xyz[1], xyz[2] + 180.0});
      xyz = dist(e2) < dist(e1) ? e2 : e1;
    }
    out[t] = xyz;
  }
  return out;
}

namespace {

const char* const kTake = "Take 001";

// Object ids: fixed and readable, so that files are reproducible.
constexpr std::int64_t kDocument = 1000, kRootModel = 2000, kStack = 3000, kLayer = 3001;
constexpr std::int64_t kGeometry = 5000, kMeshModel = 5001, kSkin = 5002, kBindPose = 5003;
std::int64_t model_id(int j) { return 10000 + j; }
std::int64_t attr_id(int j) { return 20000 + j; }
std::int64_t node_id(int j, int kind) { return 30000 + 2 * j + kind; }  // kind 0 R, 1 T
std::int64_t curve_id(int j, int kind, int axis) { return 40000 + 6 * j + 3 * kind + axis; }
std::int64_t cluster_id(int j) { return 6000 + j; }

// The Connections section: object-object and object-property links.
struct Links {
  Node& conns;
  void oo(std::int64_t child, std::int64_t parent) { conns.add("C").str("OO").i64(child).i64(parent); }
  void op(std::int64_t child, std::int64_t parent, std::string_view p) {
    conns.add("C").str("OP").i64(child).i64(parent).str(p);
  }
};

// FBXHeaderExtension, FileId, CreationTime, Creator and GlobalSettings (axes, units, time span).
void add_header(Node& root, const motion::MotionClip& clip, std::int64_t stop) {
  {
    Node& h = root.add("FBXHeaderExtension");
    h.add("FBXHeaderVersion").i32(1003);
    h.add("FBXVersion").i32(static_cast<int>(kFbxVersion));
    h.add("EncryptionType").i32(0);
    Node& ts = h.add("CreationTimeStamp");
    for (auto [n, v] : {std::pair{"Version", 1000}, {"Year", 1970}, {"Month", 1}, {"Day", 1},
                        {"Hour", 10}, {"Minute", 0}, {"Second", 0}, {"Millisecond", 0}})
      ts.add(n).i32(v);
    h.add("Creator").str("danceformer");
  }
  root.add("FileId").raw(kFileId, sizeof kFileId);
  root.add("CreationTime").str(kCreationTime);
  root.add("Creator").str("danceformer");
  Node& g = root.add("GlobalSettings");
  g.add("Version").i32(1000);
  Node& p = g.add("Properties70");
  // y up, front +z, x the coordinate axis (right-handed; Blender's table calls it Y up, -Z forward).
  prop_int(p, "UpAxis", 1);
  prop_int(p, "UpAxisSign", 1);
  prop_int(p, "FrontAxis", 2);
  prop_int(p, "FrontAxisSign", 1);
  prop_int(p, "CoordAxis", 0);
  prop_int(p, "CoordAxisSign", 1);
  prop_int(p, "OriginalUpAxis", 1);
  prop_int(p, "OriginalUpAxisSign", 1);
  prop_double(p, "UnitScaleFactor", 1.0);  // centimetres
  prop_double(p, "OriginalUnitScaleFactor", 1.0);
  prop_enum(p, "TimeMode", time_mode(clip.fps));
  prop_time(p, "TimeSpanStart", 0);
  prop_time(p, "TimeSpanStop", stop);
  prop_double(p, "CustomFrameRate", clip.fps);
}

// Documents (the scene, its active take) and the empty References.
void add_documents(Node& root) {
  Node& d = root.add("Documents");
  d.add("Count").i32(1);
  Node& doc = d.add("Document").i64(kDocument).str("Scene").str("Scene");
  Node& p = doc.add("Properties70");
  prop(p, "SourceObject", "object", "");
  prop(p, "ActiveAnimStackName", "KString", "").str(kTake);
  doc.add("RootNode").i64(0);
  root.add("References");
}

// Definitions: the count of objects of each type.
void add_definitions(Node& root, bool mesh, int num_clusters) {
  const int num_curve_nodes = kNumJoints + 1;  // a rotation per joint, the root's translation
  Node& d = root.add("Definitions");
  d.add("Version").i32(100);
  const std::pair<const char*, int> types[] = {
      {"GlobalSettings", 1},           {"Model", kNumJoints + 1},        {"NodeAttribute", kNumJoints},
      {"AnimationStack", 1},           {"AnimationLayer", 1},            {"AnimationCurveNode", num_curve_nodes},
      {"AnimationCurve", 3 * num_curve_nodes},
      {"Geometry", mesh ? 1 : 0},  {"Deformer", mesh ? 1 + num_clusters : 0},
      {"Pose", mesh ? 1 : 0}};
  int total = 0;
  for (const auto& t : types) total += t.second + (mesh && std::string_view(t.first) == "Model");
  d.add("Count").i32(total);
  for (const auto& [type, count] : types) {
    const int n = count + (mesh && std::string_view(type) == "Model");  // + the mesh's Model
    if (n > 0) d.add("ObjectType").str(type).add("Count").i32(n);
  }
}

// The "Null" root Model and a LimbNode Model (with its NodeAttribute) per joint.
void add_skeleton(Node& objects, Links& links, const FbxOptions& options) {
  const auto& sk = motion::smpl_skeleton();
  {
    Node& m = objects.add("Model").i64(kRootModel).str(name_class(options.root_name, "Model")).str("Null");
    m.add("Version").i32(232);
    Node& p = m.add("Properties70");
    prop_int(p, "DefaultAttributeIndex", -1);
    m.add("Shading").put('C', static_cast<std::uint8_t>(1));
    m.add("Culling").str("CullingOff");
    links.oo(kRootModel, 0);
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const std::string name(motion::joint_name(j, options.rig));
    Node& a = objects.add("NodeAttribute").i64(attr_id(j)).str(name_class(name, "NodeAttribute")).str("LimbNode");
    a.add("TypeFlags").str("Skeleton");
    Node& m = objects.add("Model").i64(model_id(j)).str(name_class(name, "Model")).str("LimbNode");
    m.add("Version").i32(232);
    Node& p = m.add("Properties70");
    prop_vec(p, "Lcl Translation", sk.rest_offsets_m[j] * kCm);  // the pelvis's: the origin
    prop_int(p, "DefaultAttributeIndex", 0);
    prop_enum(p, "InheritType", 1);  // eInheritRSrs: the usual parent-child transform
    m.add("Shading").put('C', static_cast<std::uint8_t>(1));
    m.add("Culling").str("CullingOff");
    links.oo(attr_id(j), model_id(j));
    links.oo(model_id(j), j == 0 ? kRootModel : model_id(sk.parents[j]));
  }
}

// The proxy figure (io/proxy_mesh.h) as a Mesh skinned by one Cluster per joint (weight 1),
// bound in the rest pose: TransformLink = the joint's rest world matrix, Transform = its
// inverse (the mesh's own matrix is the identity); a BindPose with the same matrices.
void add_mesh(Node& objects, Links& links, const FbxOptions& options, const ProxyMesh& mesh,
              const std::array<std::vector<std::int32_t>, kNumJoints>& cluster_vertices) {
  const auto& sk = motion::smpl_skeleton();
  const auto rest = sk.rest_positions_m();
  auto translation = [](const Vec3& t) {  // column-major 4x4, as FBX stores matrices
    return std::array<double, 16>{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, t.x, t.y, t.z, 1};
  };
  const int level = options.zlib_level;
  Node& g = objects.add("Geometry").i64(kGeometry).str(name_class("Body", "Geometry")).str("Mesh");
  g.add("Properties70");
  g.add("GeometryVersion").i32(124);
  std::vector<double> verts(mesh.positions.size()), normals(mesh.normals.size());
  for (std::size_t i = 0; i < verts.size(); ++i) verts[i] = mesh.positions[i] * kCm;
  for (std::size_t i = 0; i < normals.size(); ++i) normals[i] = mesh.normals[i];
  std::vector<std::int32_t> polys(mesh.indices.begin(), mesh.indices.end());
  for (std::size_t i = 2; i < polys.size(); i += 3) polys[i] = ~polys[i];  // a polygon's last index is -(i + 1)
  g.add("Vertices").array('d', verts.data(), static_cast<std::uint32_t>(verts.size()), 8, level);
  g.add("PolygonVertexIndex").array('i', polys.data(), static_cast<std::uint32_t>(polys.size()), 4, level);
  Node& ln = g.add("LayerElementNormal").i32(0);
  ln.add("Version").i32(101);
  ln.add("Name").str("");
  ln.add("MappingInformationType").str("ByVertice");
  ln.add("ReferenceInformationType").str("Direct");
  ln.add("Normals").array('d', normals.data(), static_cast<std::uint32_t>(normals.size()), 8, level);
  Node& layer = g.add("Layer").i32(0);
  layer.add("Version").i32(100);
  Node& le = layer.add("LayerElement");
  le.add("Type").str("LayerElementNormal");
  le.add("TypedIndex").i32(0);

  Node& mm = objects.add("Model").i64(kMeshModel).str(name_class("Body", "Model")).str("Mesh");
  mm.add("Version").i32(232);
  mm.add("Properties70");
  mm.add("Shading").put('C', static_cast<std::uint8_t>(1));
  mm.add("Culling").str("CullingOff");
  links.oo(kGeometry, kMeshModel);
  links.oo(kMeshModel, 0);

  Node& skin = objects.add("Deformer").i64(kSkin).str(name_class("Body", "Deformer")).str("Skin");
  skin.add("Version").i32(101);
  skin.add("Link_DeformAcuracy").f64(50.0);
  links.oo(kSkin, kGeometry);
  Node& pose = objects.add("Pose").i64(kBindPose).str(name_class("BindPose", "Pose")).str("BindPose");
  pose.add("Type").str("BindPose");
  pose.add("Version").i32(100);
  pose.add("NbPoseNodes").i32(1 + kNumJoints);
  auto pose_node = [&](std::int64_t id, const std::array<double, 16>& m) {
    Node& pn = pose.add("PoseNode");
    pn.add("Node").i64(id);
    pn.add("Matrix").array('d', m.data(), 16, 8, level);
  };
  pose_node(kMeshModel, translation({}));
  for (int j = 0; j < kNumJoints; ++j) {
    const auto link = translation(rest[j] * kCm);
    pose_node(model_id(j), link);
    if (cluster_vertices[j].empty()) continue;
    const std::string name(motion::joint_name(j, options.rig));
    Node& c = objects.add("Deformer").i64(cluster_id(j)).str(name_class("Cluster " + name, "SubDeformer")).str("Cluster");
    c.add("Version").i32(100);
    c.add("UserData").str("").str("");
    const auto& idx = cluster_vertices[j];
    const std::vector<double> weights(idx.size(), 1.0);
    c.add("Indexes").array('i', idx.data(), static_cast<std::uint32_t>(idx.size()), 4, level);
    c.add("Weights").array('d', weights.data(), static_cast<std::uint32_t>(weights.size()), 8, level);
    const auto inv = translation(rest[j] * -kCm);
    c.add("Transform").array('d', inv.data(), 16, 8, level);
    c.add("TransformLink").array('d', link.data(), 16, 8, level);
    links.oo(cluster_id(j), kSkin);
    links.oo(model_id(j), cluster_id(j));
  }
}

// The take's AnimationStack and AnimationLayer, and LINEAR curves at every frame: Lcl Rotation
// per joint, the root's Lcl Translation.
void add_animation(Node& objects, Links& links, const motion::MotionClip& clip, const FbxOptions& options,
                   std::int64_t stop) {
  const std::size_t T = clip.frames.size();
  {
    Node& s = objects.add("AnimationStack").i64(kStack).str(name_class(kTake, "AnimStack")).str("");
    Node& p = s.add("Properties70");
    prop_time(p, "LocalStart", 0);
    prop_time(p, "LocalStop", stop);
    prop_time(p, "ReferenceStart", 0);
    prop_time(p, "ReferenceStop", stop);
    objects.add("AnimationLayer").i64(kLayer).str(name_class("BaseLayer", "AnimLayer")).str("");
    links.oo(kLayer, kStack);
  }

  // Key times are the same for every curve: encoded (and deflated) once.
  std::vector<std::int64_t> key_times(T);
  for (std::size_t t = 0; t < T; ++t) key_times[t] = ticks(static_cast<double>(t) / clip.fps);
  const std::size_t time_bytes = T * sizeof(std::int64_t);
  std::string time_z;
  {
    uLongf zlen = compressBound(static_cast<uLong>(time_bytes));
    time_z.resize(zlen);
    if (compress2(reinterpret_cast<Bytef*>(time_z.data()), &zlen, reinterpret_cast<const Bytef*>(key_times.data()),
                  static_cast<uLong>(time_bytes), options.zlib_level) != Z_OK)
      throw internal_error("fbx writer: zlib compress2 failed");
    time_z.resize(zlen);
  }
  const std::int32_t linear_flags[1] = {0x00000004};  // eInterpolationLinear
  // The per-key attribute data Blender writes (slopes 0, the default tangent weights packed).
  const float attr_data[4] = {0.0f, 0.0f, 9.419963346924634e-30f, 0.0f};
  const std::int32_t ref_count[1] = {static_cast<std::int32_t>(T)};

  auto add_curves = [&](int j, int kind, const char* prop_name, const char* short_name,
                        const std::array<std::vector<float>, 3>& channels) {
    Node& cn = objects.add("AnimationCurveNode").i64(node_id(j, kind)).str(name_class(short_name, "AnimCurveNode")).str("");
    Node& p = cn.add("Properties70");
    static const char* const kAxes[3] = {"d|X", "d|Y", "d|Z"};
    for (int c = 0; c < 3; ++c) prop(p, kAxes[c], "Number", "", "A").f64(channels[c][0]);
    links.oo(node_id(j, kind), kLayer);
    links.op(node_id(j, kind), model_id(j), prop_name);
    for (int c = 0; c < 3; ++c) {
      Node& cv = objects.add("AnimationCurve").i64(curve_id(j, kind, c)).str(name_class("", "AnimCurve")).str("");
      cv.add("Default").f64(channels[c][0]);
      cv.add("KeyVer").i32(4008);
      cv.add("KeyTime").encoded_array('l', static_cast<std::uint32_t>(T), time_bytes, time_z, key_times.data());
      cv.add("KeyValueFloat").array('f', channels[c].data(), static_cast<std::uint32_t>(T), 4, options.zlib_level);
      cv.add("KeyAttrFlags").array('i', linear_flags, 1, 4, options.zlib_level);
      cv.add("KeyAttrDataFloat").array('f', attr_data, 4, 4, options.zlib_level);
      cv.add("KeyAttrRefCount").array('i', ref_count, 1, 4, options.zlib_level);
      links.op(curve_id(j, kind, c), node_id(j, kind), kAxes[c]);
    }
  };
  std::array<std::vector<float>, 3> ch;
  for (auto& c : ch) c.resize(T);
  for (int j = 0; j < kNumJoints; ++j) {
    const auto e = fbx_euler_degrees(clip, j);
    for (std::size_t t = 0; t < T; ++t)
      for (int c = 0; c < 3; ++c) ch[c][t] = static_cast<float>(e[t][c]);
    add_curves(j, 0, "Lcl Rotation", "R", ch);
  }
  for (std::size_t t = 0; t < T; ++t) {
    const Vec3 p = clip.frames[t].root_translation_m * kCm;
    ch[0][t] = static_cast<float>(p.x);
    ch[1][t] = static_cast<float>(p.y);
    ch[2][t] = static_cast<float>(p.z);
  }
  add_curves(0, 1, "Lcl Translation", "T", ch);
}

void add_takes(Node& root, std::int64_t stop) {
  Node& takes = root.add("Takes");
  takes.add("Current").str(kTake);
  Node& take = takes.add("Take").str(kTake);
  take.add("FileName").str("Take_001.tak");
  take.add("LocalTime").i64(0).i64(stop);
  take.add("ReferenceTime").i64(0).i64(stop);
}

// The file: magic, version, the top-level records, the null record and the footer.
std::string file_bytes(const Node& root, const std::string& target) {
  std::string out;
  if (root.size() + 256 > 0xffffffffu)
    throw output_error(target, ": the file would pass 4 GiB (FBX 7.4 offsets are 32-bit)");
  out.reserve(root.size() + 256);
  out.append(kMagic, sizeof kMagic);  // 23 bytes with the terminating \0
  Node::append_u32(out, kFbxVersion);
  for (const auto& c : root.children) c.write(out);
  out.append(kNullRecord, '\0');
  out.append(reinterpret_cast<const char*>(kFooterId), sizeof kFooterId);
  out.append(4, '\0');
  const std::size_t pad = 16 - out.size() % 16;  // 1..16
  out.append(pad, '\0');
  Node::append_u32(out, kFbxVersion);
  out.append(120, '\0');
  out.append(reinterpret_cast<const char*>(kFooterMagic), sizeof kFooterMagic);
  return out;
}

}  // namespace

std::string fbx_bytes(const motion::MotionClip& clip, const FbxOptions& options, const std::string& target) {
  options.validate();
  {
    const auto err = clip.validation_error();
    if (!err.empty()) throw internal_error(target, ": refusing to write an invalid motion: ", err);
  }
  const std::int64_t stop = ticks(clip.duration_s());
  Node root("");
  add_header(root, clip, stop);
  add_documents(root);
  const ProxyMesh mesh = options.mesh ? proxy_mesh() : ProxyMesh{};
  std::array<std::vector<std::int32_t>, kNumJoints> cluster_vertices;
  for (std::size_t v = 0; v < mesh.joints.size() / 4; ++v) cluster_vertices[mesh.joints[4 * v]].push_back(static_cast<std::int32_t>(v));
  int num_clusters = 0;
  for (const auto& c : cluster_vertices) num_clusters += !c.empty();
  add_definitions(root, options.mesh, num_clusters);
  Node& objects = root.add("Objects");
  Links links{root.add("Connections")};
  add_skeleton(objects, links, options);
  if (options.mesh) add_mesh(objects, links, options, mesh, cluster_vertices);
  add_animation(objects, links, clip, options, stop);
  add_takes(root, stop);
  return file_bytes(root, target);
}

void write_fbx(const std::filesystem::path& path, const motion::MotionClip& clip, const FbxOptions& options) {
  write_file_atomic(path, fbx_bytes(clip, options, path.string()));
}

}  // namespace df::io

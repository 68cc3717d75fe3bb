#include "motion/skeleton.h"

#include <algorithm>
#include <cctype>
#include <string>

#include "base/error.h"

namespace df::motion {

namespace {

// The one table of joint names per rig (Rig order: SMPL, Mixamo, Unreal, Unity); docs/FORMATS.md
// "Rig names" gives the sources and the joints a rig has no bone for (SMPL's hands: the middle
// finger's first bone, the closest bone each rig has).
constexpr PerJoint<std::array<std::string_view, 4>> kRigNames = {{
    {"Pelvis", "mixamorig:Hips", "pelvis", "Hips"},
    {"L_Hip", "mixamorig:LeftUpLeg", "thigh_l", "LeftUpperLeg"},
    {"R_Hip", "mixamorig:RightUpLeg", "thigh_r", "RightUpperLeg"},
    {"Spine1", "mixamorig:Spine", "spine_01", "Spine"},
    {"L_Knee", "mixamorig:LeftLeg", "calf_l", "LeftLowerLeg"},
    {"R_Knee", "mixamorig:RightLeg", "calf_r", "RightLowerLeg"},
    {"Spine2", "mixamorig:Spine1", "spine_02", "Chest"},
    {"L_Ankle", "mixamorig:LeftFoot", "foot_l", "LeftFoot"},
    {"R_Ankle", "mixamorig:RightFoot", "foot_r", "RightFoot"},
    {"Spine3", "mixamorig:Spine2", "spine_03", "UpperChest"},
    {"L_Foot", "mixamorig:LeftToeBase", "ball_l", "LeftToes"},
    {"R_Foot", "mixamorig:RightToeBase", "ball_r", "RightToes"},
    {"Neck", "mixamorig:Neck", "neck_01", "Neck"},
    {"L_Collar", "mixamorig:LeftShoulder", "clavicle_l", "LeftShoulder"},
    {"R_Collar", "mixamorig:RightShoulder", "clavicle_r", "RightShoulder"},
    {"Head", "mixamorig:Head", "head", "Head"},
    {"L_Shoulder", "mixamorig:LeftArm", "upperarm_l", "LeftUpperArm"},
    {"R_Shoulder", "mixamorig:RightArm", "upperarm_r", "RightUpperArm"},
    {"L_Elbow", "mixamorig:LeftForeArm", "lowerarm_l", "LeftLowerArm"},
    {"R_Elbow", "mixamorig:RightForeArm", "lowerarm_r", "RightLowerArm"},
    {"L_Wrist", "mixamorig:LeftHand", "hand_l", "LeftHand"},
    {"R_Wrist", "mixamorig:RightHand", "hand_r", "RightHand"},
    {"L_Hand", "mixamorig:LeftHandMiddle1", "middle_01_l", "LeftMiddleProximal"},
    {"R_Hand", "mixamorig:RightHandMiddle1", "middle_01_r", "RightMiddleProximal"},
}};

constexpr PerJoint<std::string_view> smpl_column() {
  PerJoint<std::string_view> out{};
  for (int j = 0; j < kNumJoints; ++j) out[j] = kRigNames[j][0];
  return out;
}
constexpr PerJoint<std::string_view> kNames = smpl_column();

constexpr PerJoint<std::string_view> kSmplxNames = {
    "pelvis",      "left_hip",    "right_hip",      "spine1",         "left_knee",
    "right_knee",  "spine2",      "left_ankle",     "right_ankle",    "spine3",
    "left_foot",   "right_foot",  "neck",           "left_collar",    "right_collar",
    "head",        "left_shoulder", "right_shoulder", "left_elbow",   "right_elbow",
    "left_wrist",  "right_wrist", "left_hand",      "right_hand"};

constexpr PerJoint<int> kParents = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8,
                                    9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};

// ref: Stanford-TML/EDGE vis.py smpl_offsets (../shared/docs/SPECS.md §6.2), metres.
constexpr PerJoint<Vec3> kOffsets = {{
    {0.0, 0.0, 0.0},
    {0.05858135, -0.08228004, -0.01766408},
    {-0.06030973, -0.09051332, -0.01354254},
    {0.00443945, 0.12440352, -0.03838522},
    {0.04345142, -0.38646945, 0.008037},
    {-0.04325663, -0.38368791, -0.00484304},
    {0.00448844, 0.1379564, 0.02682033},
    {-0.01479032, -0.42687458, -0.037428},
    {0.01905555, -0.4200455, -0.03456167},
    {-0.00226458, 0.05603239, 0.00285505},
    {0.04105436, -0.06028581, 0.12204243},
    {-0.03483987, -0.06210566, 0.13032329},
    {-0.0133902, 0.21163553, -0.03346758},
    {0.07170245, 0.11399969, -0.01889817},
    {-0.08295366, 0.11247234, -0.02370739},
    {0.01011321, 0.08893734, 0.05040987},
    {0.12292141, 0.04520509, -0.019046},
    {-0.11322832, 0.04685326, -0.00847207},
    {0.2553319, -0.01564902, -0.02294649},
    {-0.26012748, -0.01436928, -0.03126873},
    {0.26570925, 0.01269811, -0.00737473},
    {-0.26910836, 0.00679372, -0.00602676},
    {0.08669055, -0.01063603, -0.01559429},
    {-0.0887537, -0.00865157, -0.01010708},
}};

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

}  // namespace

const Skeleton& smpl_skeleton() {
  static const Skeleton s{kNames, kParents, kOffsets};
  return s;
}

int mirror_joint(int joint) {
  // Pairs by name: L_x <-> R_x (SMPL order keeps each pair adjacent, left first).
  static constexpr PerJoint<int> kMirror = {0,  2,  1,  3,  5,  4,  6,  8,  7,  9,  11, 10,
                                            12, 14, 13, 15, 17, 16, 19, 18, 21, 20, 23, 22};
  return kMirror.at(joint);
}

PerJoint<Vec3> Skeleton::rest_positions_m() const {
  PerJoint<Vec3> p{};
  for (int j = 0; j < kNumJoints; ++j) {
    p[j] = parents[j] == kNoParent ? rest_offsets_m[j] : p[parents[j]] + rest_offsets_m[j];
  }
  return p;
}

std::optional<int> Skeleton::find(std::string_view name_in) const {
  std::string name = lower(name_in);
  if (name.rfind("m_avg_", 0) == 0) name = name.substr(6);
  for (int j = 0; j < kNumJoints; ++j) {
    if (lower(names[j]) == name || kSmplxNames[j] == name) return j;
  }
  return std::nullopt;
}

std::string_view rig_name(Rig rig) {
  switch (rig) {
    case Rig::kSmpl: return "smpl";
    case Rig::kMixamo: return "mixamo";
    case Rig::kUnreal: return "unreal";
    case Rig::kUnity: return "unity";
  }
  throw internal_error("rig_name: bad rig ", static_cast<int>(rig));
}

std::string rig_choices() {
  std::string out;
  for (Rig r : kRigs) out += (out.empty() ? "" : ", ") + std::string(rig_name(r));
  return out;
}

Rig rig_from_string(std::string_view name) {
  const std::string l = lower(name);
  for (Rig r : kRigs) {
    if (l == rig_name(r)) return r;
  }
  throw usage_error("unknown rig \"", name, "\" (one of ", rig_choices(), ")");
}

std::string_view joint_name(int joint, Rig rig) {
  return kRigNames.at(joint).at(static_cast<size_t>(rig));
}

std::optional<int> find_rig_joint(std::string_view name_in, Rig rig) {
  std::string name = lower(name_in);
  const size_t col = static_cast<size_t>(rig);
  if (rig == Rig::kMixamo) {
    // Mixamo bones live in a namespace ("mixamorig:", "mixamorig1:", ...), often dropped, or
    // with its colon stripped (three.js: "mixamorigHips").
    if (auto c = name.rfind(':'); c != std::string::npos) {
      name = name.substr(c + 1);
    } else if (name.rfind("mixamorig", 0) == 0) {
      size_t k = 9;
      while (k < name.size() && std::isdigit(static_cast<unsigned char>(name[k]))) ++k;
      name = name.substr(k);
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    std::string want = lower(kRigNames[j][col]);
    if (rig == Rig::kMixamo) want = want.substr(want.rfind(':') + 1);
    if (want == name) return j;
  }
  return std::nullopt;
}

std::optional<Rig> detect_rig(std::span<const std::string> names, int baseline_matches) {
  std::optional<Rig> best;
  int best_count = baseline_matches;
  for (Rig r : kRigs) {
    if (r == Rig::kSmpl) continue;
    int count = 0;
    for (const auto& n : names) count += find_rig_joint(n, r).has_value();
    if (count > best_count) {
      best = r;
      best_count = count;
    }
  }
  return best;
}

std::vector<std::vector<int>> Skeleton::levels() const {
  PerJoint<int> depth{};
  int max_depth = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    depth[j] = parents[j] == kNoParent ? 0 : depth[parents[j]] + 1;
    max_depth = std::max(max_depth, depth[j]);
  }
  std::vector<std::vector<int>> out(max_depth + 1);
  for (int j = 0; j < kNumJoints; ++j) out[depth[j]].push_back(j);
  return out;
}

}  // namespace df::motion

#include "motion/skeleton.h"

#include <algorithm>
#include <cctype>
#include <string>

namespace df::motion {

namespace {

constexpr PerJoint<std::string_view> kNames = {
    "Pelvis",  "L_Hip",   "R_Hip",      "Spine1",     "L_Knee",     "R_Knee",
    "Spine2",  "L_Ankle", "R_Ankle",    "Spine3",     "L_Foot",     "R_Foot",
    "Neck",    "L_Collar", "R_Collar",  "Head",       "L_Shoulder", "R_Shoulder",
    "L_Elbow", "R_Elbow", "L_Wrist",    "R_Wrist",    "L_Hand",     "R_Hand"};

constexpr PerJoint<std::string_view> kSmplxNames = {
    "pelvis",      "left_hip",    "right_hip",      "spine1",         "left_knee",
    "right_knee",  "spine2",      "left_ankle",     "right_ankle",    "spine3",
    "left_foot",   "right_foot",  "neck",           "left_collar",    "right_collar",
    "head",        "left_shoulder", "right_shoulder", "left_elbow",   "right_elbow",
    "left_wrist",  "right_wrist", "left_hand",      "right_hand"};

constexpr PerJoint<int> kParents = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8,
                                    9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};

// ref: Stanford-TML/EDGE vis.py smpl_offsets (SPECS.md §6.2), metres.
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

std::string_view smplx_name(int joint) { return kSmplxNames.at(joint); }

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

#include "data/dwm.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/json_file.h"
#include "base/file.h"

namespace df::data {

namespace fs = std::filesystem;
using motion::kNumJoints;
using motion::PerJoint;
using motion::Quat;
using motion::Vec3;

namespace {

double number_at(const nlohmann::json& v, const fs::path& file, const char* what, size_t t) {
  if (!v.is_number()) throw input_error(file.string(), ": ", what, " frame ", t, ": not a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw input_error(file.string(), ": ", what, " frame ", t, ": not finite");
  return x;
}

Vec3 vec3_at(const nlohmann::json& v, const fs::path& file, const char* what, size_t t) {
  if (!v.is_array() || v.size() != 3) {
    throw input_error(file.string(), ": ", what, " frame ", t, ": expected 3 numbers");
  }
  return {number_at(v[0], file, what, t), number_at(v[1], file, what, t),
          number_at(v[2], file, what, t)};
}

// ---- small rotation helpers --------------------------------------------------------------

Vec3 orthogonal_part(const Vec3& v, const Vec3& unit_axis) {
  return v - unit_axis * motion::dot(v, unit_axis);
}

// The rotation that takes the rest frame (primary, secondary) onto the observed frame: the
// primary directions match exactly, the secondary ones as closely as the primary allows.
// ref: the two-vector "look-at" (TRIAD) construction, Black 1964 / Shuster 1981.
Quat frame_rotation(const Vec3& rest_primary, const Vec3& rest_secondary, const Vec3& obs_primary,
                    const Vec3& obs_secondary) {
  const Vec3 ra = motion::normalized(rest_primary);
  const Vec3 oa = motion::normalized(obs_primary);
  const Vec3 rb = motion::normalized(orthogonal_part(rest_secondary, ra));
  const Vec3 ob = motion::normalized(orthogonal_part(obs_secondary, oa));
  if (motion::norm(rb) < 0.5 || motion::norm(ob) < 0.5) return motion::rotation_between(ra, oa);
  const Vec3 rc = motion::cross(ra, rb), oc = motion::cross(oa, ob);
  // R = [oa ob oc] [ra rb rc]^T
  motion::Mat3 m{};
  const Vec3 o[3] = {oa, ob, oc}, r[3] = {ra, rb, rc};
  auto comp = [](const Vec3& v, int i) { return i == 0 ? v.x : (i == 1 ? v.y : v.z); };
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += comp(o[k], i) * comp(r[k], j);
      m[i][j] = s;
    }
  }
  return motion::normalized(motion::from_matrix(m));
}

double smoothstep01(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// The hinge axis of a two-bone limb (knee, elbow): the normal of the limb plane
// cross(upper, lower) when the limb is bent (sin of the bend above ~0.1, and bending the
// natural way: towards `fallback`'s side), blended smoothly into `fallback` as it straightens.
// *weight_out receives the blend weight of the plane normal (0 = straight, 1 = bent).
Vec3 hinge_axis(const Vec3& upper, const Vec3& lower, const Vec3& fallback, double* weight_out) {
  const Vec3 n = motion::cross(motion::normalized(upper), motion::normalized(lower));
  const double s = motion::norm(n);
  const Vec3 fb = motion::normalized(fallback);
  *weight_out = 0;
  if (s < 1e-9) return fb;
  const Vec3 nn = n / s;
  const double w = motion::dot(nn, fb) > 0 ? smoothstep01((s - 0.1) / 0.25) : 0.0;
  *weight_out = w;
  const Vec3 blended = nn * w + fb * (1 - w);
  return motion::norm(blended) > 1e-9 ? motion::normalized(blended) : fb;
}

// Two-bone limb IK with a hinge middle joint (knee about local +x, elbow about local -/+y).
// The upper joint's world rotation takes the rest upper bone onto the observed one; its twist
// about that bone is first taken from the limb plane (hinge_axis), then corrected exactly so
// that the observed lower bone is reachable by a pure hinge rotation of the middle joint:
// with a = G h, the twist psi about the upper bone solves dot(lower, T(psi) a) = dot(l_rest, h)
// (a hinge rotation keeps the lower bone's component along its axis), the root nearest the
// plane estimate, applied in proportion to the bend weight (a straight limb has no twist
// information). The middle joint then takes the rest lower bone onto the observed one with its
// hinge kept on the upper joint's. ref: analytic two-bone IK (e.g. Kallmann 2008, "Analytical
// inverse kinematics with body posture control"), the swing-twist decomposition.
// `upper` aims the upper bone; `lower_from_mid` gives the lower bone's aim from the middle joint
// once the upper bone is placed; plane_upper / plane_lower are the observed bones (the plane).
void solve_limb(const Vec3& off_mid, const Vec3& off_end, const Vec3& hinge_rest, const Vec3& upper,
                const std::function<Vec3(const Vec3&)>& lower_from_mid, const Vec3& plane_upper,
                const Vec3& plane_lower, const Vec3& fallback, Quat* g_upper, Quat* g_mid) {
  double w = 0;
  const Vec3 axis = hinge_axis(plane_upper, plane_lower, fallback, &w);
  Quat g = frame_rotation(off_mid, hinge_rest, upper, axis);
  const Vec3 lower = lower_from_mid(motion::normalized(upper) * motion::norm(off_mid));
  if (w > 0) {
    const Vec3 u = motion::normalized(upper), l = motion::normalized(lower);
    const Vec3 h = motion::normalized(hinge_rest);
    const double c = motion::dot(motion::normalized(off_end), h);
    const Vec3 a = motion::rotate(g, h);
    const Vec3 a_par = u * motion::dot(a, u), a_perp = a - a_par;
    const double A = motion::dot(l, a_perp), B = motion::dot(l, motion::cross(u, a_perp));
    const double C = c - motion::dot(l, a_par);
    const double R = std::hypot(A, B);
    if (R > 1e-9) {
      const double base = std::atan2(B, A), spread = std::acos(std::clamp(C / R, -1.0, 1.0));
      auto wrap = [](double x) { return std::remainder(x, 2 * M_PI); };
      const double p1 = wrap(base + spread), p2 = wrap(base - spread);
      const double psi = std::abs(p1) < std::abs(p2) ? p1 : p2;
      g = motion::normalized(motion::from_axis_angle(u, w * psi) * g);
    }
  }
  *g_upper = g;
  *g_mid = frame_rotation(off_end, hinge_rest, lower, motion::rotate(g, hinge_rest));
}

Quat fractional(const Quat& q, double f) { return motion::slerp(Quat::identity(), q, f); }

// Observed targets of one frame, metres, in the project's frame.
struct Targets {
  Vec3 hip_l, hip_r, knee_l, knee_r, ankle_l, ankle_r, heel_l, heel_r, toe_l, toe_r;
  Vec3 sh_l, sh_r, elbow_l, elbow_r, wrist_l, wrist_r, head_c, head_lateral, lower_spine;
  Vec3 hip_mid() const { return (hip_l + hip_r) * 0.5; }
  Vec3 sh_mid() const { return (sh_l + sh_r) * 0.5; }
};

Targets targets_of(const DwmFrame& f_cm) {
  namespace d = dwm;
  auto p = [&](int i) { return f_cm[i] * 0.01; };  // cm -> m
  Targets t;
  t.hip_l = p(d::kLHip), t.hip_r = p(d::kRHip);
  t.knee_l = p(d::kLKnee), t.knee_r = p(d::kRKnee);
  t.ankle_l = p(d::kLAnkle), t.ankle_r = p(d::kRAnkle);
  t.heel_l = p(d::kLHeel), t.heel_r = p(d::kRHeel);
  t.toe_l = p(d::kLToe), t.toe_r = p(d::kRToe);
  t.sh_l = p(d::kLShoulder), t.sh_r = p(d::kRShoulder);
  t.elbow_l = p(d::kLElbow), t.elbow_r = p(d::kRElbow);
  t.wrist_l = p(d::kLWrist), t.wrist_r = p(d::kRWrist);
  t.head_c = (p(d::kHeadLeft) + p(d::kHeadRight)) * 0.5;
  t.head_lateral = p(d::kHeadLeft) - p(d::kHeadRight);
  t.lower_spine = p(d::kLowerSpine);
  return t;
}

namespace J {  // SMPL joint indices
enum : int {
  kPelvis = 0, kLHip, kRHip, kSpine1, kLKnee, kRKnee, kSpine2, kLAnkle, kRAnkle, kSpine3,
  kLFoot, kRFoot, kNeck, kLCollar, kRCollar, kHead, kLShoulder, kRShoulder, kLElbow, kRElbow,
  kLWrist, kRWrist, kLHand, kRHand
};
}

// Pelvis: the hip line exactly, the lower-spine point for the forward tilt. Sets g[pelvis];
// returns the root translation on `sk`.
Vec3 solve_pelvis(const motion::Skeleton& sk, const Targets& t, PerJoint<Quat>& g) {
  const auto& off = sk.rest_offsets_m;
  const PerJoint<Vec3> rest = sk.rest_positions_m();
  const Vec3 rest_hip_mid = (off[J::kLHip] + off[J::kRHip]) * 0.5;
  g[J::kPelvis] = frame_rotation(off[J::kLHip] - off[J::kRHip], rest[J::kSpine1] - rest_hip_mid,
                                 t.hip_l - t.hip_r, t.lower_spine - t.hip_mid());
  return t.hip_mid() - motion::rotate(g[J::kPelvis], rest_hip_mid);
}

// The shoulder midpoint the spine rotations g place, spine1 at spine1_pos.
Vec3 shoulder_mid_of(const motion::Skeleton& sk, const PerJoint<Quat>& g, const Vec3& spine1_pos) {
  const auto& off = sk.rest_offsets_m;
  const Vec3 rest_sh_from_spine3 = (off[J::kLCollar] + off[J::kLShoulder] + off[J::kRCollar] + off[J::kRShoulder]) * 0.5;
  const Vec3 s2 = spine1_pos + motion::rotate(g[J::kSpine1], off[J::kSpine2]);
  const Vec3 s3 = s2 + motion::rotate(g[J::kSpine2], off[J::kSpine3]);
  return s3 + motion::rotate(g[J::kSpine3], rest_sh_from_spine3);
}

// Chest (spine3): the shoulder line exactly, lower-spine -> shoulder-mid for the tilt; the
// pelvis-to-chest rotation is shared equally by spine1, spine2, spine3. The SMPL spine is not
// straight, so the equal split leaves the shoulder midpoint off the observed hip-mid ->
// shoulder-mid line. A few fixed-point steps swing spine1 about its own joint onto the observed
// shoulder midpoint and re-split the rest between spine2 and spine3 (the chest keeps its
// rotation), which converges geometrically (to 1e-9 m within the 30 steps allowed). Sets the
// spine and collar rotations of g; returns spine1's position.
Vec3 solve_spine(const motion::Skeleton& sk, const Targets& t, const Vec3& root_m, PerJoint<Quat>& g) {
  const auto& off = sk.rest_offsets_m;
  const PerJoint<Vec3> rest = sk.rest_positions_m();
  const Vec3 rest_sh_mid = (rest[J::kLShoulder] + rest[J::kRShoulder]) * 0.5;
  const Quat chest = frame_rotation(rest[J::kLShoulder] - rest[J::kRShoulder],
                                    rest_sh_mid - rest[J::kSpine1], t.sh_l - t.sh_r,
                                    t.sh_mid() - t.lower_spine);
  Quat rel = motion::conjugate(g[J::kPelvis]) * chest;
  if (rel.w < 0) rel = motion::negated(rel);
  const Quat third = fractional(rel, 1.0 / 3.0);
  g[J::kSpine1] = g[J::kPelvis] * third;
  g[J::kSpine2] = g[J::kSpine1] * third;
  g[J::kSpine3] = chest;
  const Vec3 spine1_pos = root_m + motion::rotate(g[J::kPelvis], off[J::kSpine1]);
  // The observed shoulder midpoint relative to the observed hip midpoint, carried over to the
  // retargeted hip midpoint (= the observed one by construction of the root).
  const Vec3 target_sh_mid = t.sh_mid();
  for (int it = 0; it < 30; ++it) {
    const Vec3 cur = shoulder_mid_of(sk, g, spine1_pos);
    if (motion::norm(cur - target_sh_mid) < 1e-9) break;
    const Quat swing = motion::rotation_between(cur - spine1_pos, target_sh_mid - spine1_pos);
    g[J::kSpine1] = motion::normalized(swing * g[J::kSpine1]);
    Quat rest2 = motion::conjugate(g[J::kSpine1]) * chest;
    if (rest2.w < 0) rest2 = motion::negated(rest2);
    g[J::kSpine2] = motion::normalized(g[J::kSpine1] * fractional(rest2, 0.5));
    g[J::kSpine3] = chest;
  }
  g[J::kLCollar] = g[J::kSpine3];
  g[J::kRCollar] = g[J::kSpine3];
  return spine1_pos;
}

// Neck: aims the head joint along the observed shoulder-mid -> head-centre direction, twist
// from the two head points (right -> left = +x).
void solve_neck(const motion::Skeleton& sk, const Targets& t, const Vec3& spine1_pos, const Vec3& spine3_pos,
                PerJoint<Quat>& g) {
  const auto& off = sk.rest_offsets_m;
  const Vec3 neck_pos = spine3_pos + motion::rotate(g[J::kSpine3], off[J::kNeck]);
  const Vec3 sh_mid = shoulder_mid_of(sk, g, spine1_pos);
  const PerJoint<Vec3> restp = sk.rest_positions_m();
  const double head_len =
      motion::norm(restp[J::kHead] - (restp[J::kLShoulder] + restp[J::kRShoulder]) * 0.5);
  const Vec3 head_target = sh_mid + motion::normalized(t.head_c - t.sh_mid()) * head_len;
  g[J::kNeck] = frame_rotation(off[J::kHead], Vec3{1, 0, 0}, head_target - neck_pos, t.head_lateral);
  g[J::kHead] = g[J::kNeck];
}

// The joints of one limb and their observed positions.
struct LegJoints {
  int hip, knee, ankle, foot;
  Vec3 p_hip, p_knee, p_ankle, p_heel, p_toe;
};
struct ArmJoints {
  int shoulder, elbow, wrist, hand;
  double side;  // +1 left, -1 right
  Vec3 p_sh, p_el, p_wr;
};

// Leg: thigh and shin directions exactly, the knee hinge (+x in the rest pose) from the leg
// plane, falling back to the foot's forward direction for a straight leg; the ankle from
// ankle->toe with the foot plane (heel, ankle, toe) for its roll.
void solve_leg(const motion::Skeleton& sk, const LegJoints& l, bool aim, const Vec3& root_m, PerJoint<Quat>& g) {
  const auto& off = sk.rest_offsets_m;
  const Vec3 hip_pos = aim ? root_m + motion::rotate(g[J::kPelvis], off[l.hip]) : l.p_hip;
  const Vec3 thigh = l.p_knee - hip_pos;
  const Vec3 foot_fwd = l.p_toe - l.p_heel;
  solve_limb(off[l.knee], off[l.ankle], Vec3{1, 0, 0}, thigh,
             [&](const Vec3& knee_rel) { return l.p_ankle - (aim ? hip_pos + knee_rel : l.p_knee); },
             l.p_knee - l.p_hip, l.p_ankle - l.p_knee, motion::cross(foot_fwd, l.p_knee - l.p_hip), &g[l.hip],
             &g[l.knee]);
  const Vec3 ankle_pos =
      aim ? hip_pos + motion::rotate(g[l.hip], off[l.knee]) + motion::rotate(g[l.knee], off[l.ankle]) : l.p_ankle;
  const Vec3 lateral = motion::cross(l.p_ankle - l.p_heel, l.p_toe - l.p_heel);
  g[l.ankle] = frame_rotation(off[l.foot], Vec3{1, 0, 0}, l.p_toe - ankle_pos, lateral);
  g[l.foot] = g[l.ankle];
}

// Arm: upper arm and forearm directions exactly; the elbow hinge from the arm plane (rest: -y
// for the left arm, +y for the right, i.e. the forearm flexes forward from the T-pose), falling
// back for a straight arm to the twist the parent (collar) frame carries.
void solve_arm(const motion::Skeleton& sk, const ArmJoints& a, bool aim, const Vec3& spine3_pos, PerJoint<Quat>& g) {
  const auto& off = sk.rest_offsets_m;
  const int collar = sk.parents[a.shoulder];
  const Vec3 sh_pos =
      aim ? spine3_pos + motion::rotate(g[J::kSpine3], off[collar]) + motion::rotate(g[collar], off[a.shoulder])
          : a.p_sh;
  const Vec3 upper = a.p_el - sh_pos;
  const Vec3 rest_hinge{0, -a.side, 0};
  const Quat swing = motion::rotation_between(motion::rotate(g[collar], off[a.elbow]), upper);
  const Vec3 fallback = motion::rotate(swing * g[collar], rest_hinge);
  solve_limb(off[a.elbow], off[a.wrist], rest_hinge, upper,
             [&](const Vec3& elbow_rel) { return a.p_wr - (aim ? sh_pos + elbow_rel : a.p_el); },
             a.p_el - a.p_sh, a.p_wr - a.p_el, fallback, &g[a.shoulder], &g[a.elbow]);
  g[a.wrist] = g[a.elbow];
  g[a.hand] = g[a.elbow];
}

// Solves one frame on a skeleton (the unified one, or one scaled to the dancer: the rotations
// do not depend on the bone lengths except through the synthesised neck position).
// With aim = true the bones are aimed from the parent joint's solved position (on `sk`, the
// dancer-scaled skeleton) at the observed child, so that bone-length jitter in the data does
// not accumulate along the chains; with aim = false from the observed parent. The root
// translation returned is for `out` (the unified skeleton).
motion::Pose solve_frame(const motion::Skeleton& sk, const Targets& t, bool aim, const motion::Skeleton& out) {
  const auto& off = sk.rest_offsets_m;
  PerJoint<Quat> g;  // world rotations
  g.fill(Quat::identity());
  const Vec3 root_m = solve_pelvis(sk, t, g);
  const Vec3 spine1_pos = solve_spine(sk, t, root_m, g);
  const Vec3 spine3_pos = spine1_pos + motion::rotate(g[J::kSpine1], off[J::kSpine2]) +
                          motion::rotate(g[J::kSpine2], off[J::kSpine3]);
  solve_neck(sk, t, spine1_pos, spine3_pos, g);
  solve_leg(sk, {J::kLHip, J::kLKnee, J::kLAnkle, J::kLFoot, t.hip_l, t.knee_l, t.ankle_l, t.heel_l, t.toe_l}, aim,
            root_m, g);
  solve_leg(sk, {J::kRHip, J::kRKnee, J::kRAnkle, J::kRFoot, t.hip_r, t.knee_r, t.ankle_r, t.heel_r, t.toe_r}, aim,
            root_m, g);
  solve_arm(sk, {J::kLShoulder, J::kLElbow, J::kLWrist, J::kLHand, 1.0, t.sh_l, t.elbow_l, t.wrist_l}, aim,
            spine3_pos, g);
  solve_arm(sk, {J::kRShoulder, J::kRElbow, J::kRWrist, J::kRHand, -1.0, t.sh_r, t.elbow_r, t.wrist_r}, aim,
            spine3_pos, g);

  motion::Pose pose;
  pose.local_rotations = motion::world_to_local(sk, g);
  const Vec3 out_hip_mid = (out.rest_offsets_m[J::kLHip] + out.rest_offsets_m[J::kRHip]) * 0.5;
  pose.root_translation_m = t.hip_mid() - motion::rotate(g[J::kPelvis], out_hip_mid);
  return pose;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

double angle_deg(const Vec3& a, const Vec3& b) {
  const double c = std::clamp(motion::dot(motion::normalized(a), motion::normalized(b)), -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

// The unified skeleton with its bones scaled to the mean lengths over `tg` (limbs along the
// bone, hip and shoulder widths laterally, spine and neck uniformly to the torso and head
// heights).
motion::Skeleton dancer_skeleton(const std::vector<Targets>& tg, double* scale_leg, double* scale_arm) {
  const motion::Skeleton& base = motion::smpl_skeleton();
  // The dancer's mean segment lengths.
  auto mean_len = [&](auto f) {
    double s = 0;
    for (const auto& t : tg) s += motion::norm(f(t));
    return s / static_cast<double>(tg.size());
  };
  const auto& o = base.rest_offsets_m;
  const PerJoint<Vec3> rest = base.rest_positions_m();
  motion::Skeleton sk = base;
  auto scale_to = [&](int j, double len) { sk.rest_offsets_m[j] = motion::normalized(o[j]) * len; };
  const double hip_w = mean_len([](const Targets& t) { return t.hip_l - t.hip_r; });
  const double s_hip = hip_w / motion::norm(o[J::kLHip] - o[J::kRHip]);
  // Widths are scaled laterally only (x), so the joint heights along the spine, and with them
  // the torso's direction, stay those the rotations were solved for.
  sk.rest_offsets_m[J::kLHip].x = o[J::kLHip].x * s_hip;
  sk.rest_offsets_m[J::kRHip].x = o[J::kRHip].x * s_hip;
  const double thigh_l = mean_len([](const Targets& t) { return t.knee_l - t.hip_l; });
  const double thigh_r = mean_len([](const Targets& t) { return t.knee_r - t.hip_r; });
  const double shin_l = mean_len([](const Targets& t) { return t.ankle_l - t.knee_l; });
  const double shin_r = mean_len([](const Targets& t) { return t.ankle_r - t.knee_r; });
  scale_to(J::kLKnee, thigh_l), scale_to(J::kRKnee, thigh_r);
  scale_to(J::kLAnkle, shin_l), scale_to(J::kRAnkle, shin_r);
  scale_to(J::kLFoot, mean_len([](const Targets& t) { return t.toe_l - t.ankle_l; }));
  scale_to(J::kRFoot, mean_len([](const Targets& t) { return t.toe_r - t.ankle_r; }));
  const double up_l = mean_len([](const Targets& t) { return t.elbow_l - t.sh_l; });
  const double up_r = mean_len([](const Targets& t) { return t.elbow_r - t.sh_r; });
  const double fo_l = mean_len([](const Targets& t) { return t.wrist_l - t.elbow_l; });
  const double fo_r = mean_len([](const Targets& t) { return t.wrist_r - t.elbow_r; });
  scale_to(J::kLElbow, up_l), scale_to(J::kRElbow, up_r);
  scale_to(J::kLWrist, fo_l), scale_to(J::kRWrist, fo_r);
  *scale_leg = (thigh_l + thigh_r + shin_l + shin_r) /
                  (motion::norm(o[J::kLKnee]) + motion::norm(o[J::kRKnee]) +
                   motion::norm(o[J::kLAnkle]) + motion::norm(o[J::kRAnkle]));
  *scale_arm = (up_l + up_r + fo_l + fo_r) /
                  (motion::norm(o[J::kLElbow]) + motion::norm(o[J::kRElbow]) +
                   motion::norm(o[J::kLWrist]) + motion::norm(o[J::kRWrist]));
  // Shoulder width: collars and shoulders scaled together.
  const double sh_w = mean_len([](const Targets& t) { return t.sh_l - t.sh_r; });
  const double s_sh = sh_w / motion::norm(rest[J::kLShoulder] - rest[J::kRShoulder]);
  for (int j : {J::kLCollar, J::kRCollar, J::kLShoulder, J::kRShoulder}) sk.rest_offsets_m[j].x = o[j].x * s_sh;
  // Torso: spine offsets scaled so that hip-mid -> shoulder-mid has the dancer's length.
  const double torso = mean_len([](const Targets& t) { return t.sh_mid() - t.hip_mid(); });
  auto torso_len = [&](double s) {
    motion::Skeleton k = sk;
    for (int j : {J::kSpine1, J::kSpine2, J::kSpine3}) k.rest_offsets_m[j] = o[j] * s;
    const auto p = k.rest_positions_m();
    return motion::norm((p[J::kLShoulder] + p[J::kRShoulder]) * 0.5 - (p[J::kLHip] + p[J::kRHip]) * 0.5);
  };
  double lo = 0.2, hi = 3.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (torso_len(mid) < torso ? lo : hi) = mid;
  }
  for (int j : {J::kSpine1, J::kSpine2, J::kSpine3}) sk.rest_offsets_m[j] = o[j] * lo;
  // Neck + head: shoulder-mid -> head joint has the dancer's shoulder-mid -> head-centre length.
  const double head = mean_len([](const Targets& t) { return t.head_c - t.sh_mid(); });
  {
    const auto p = sk.rest_positions_m();
    const double rest_head = motion::norm(p[J::kHead] - (p[J::kLShoulder] + p[J::kRShoulder]) * 0.5);
    // Approximate: scale neck and head offsets by the ratio (the shoulder mid stays put).
    const Vec3 sh_mid = (p[J::kLShoulder] + p[J::kRShoulder]) * 0.5;
    const Vec3 spine3 = p[J::kSpine3];
    double a = 0.2, b = 3.0;
    for (int it = 0; it < 60; ++it) {
      const double m = 0.5 * (a + b);
      const Vec3 h = spine3 + (o[J::kNeck] + o[J::kHead]) * m;
      (motion::norm(h - sh_mid) < head ? a : b) = m;
    }
    (void)rest_head;
    sk.rest_offsets_m[J::kNeck] = o[J::kNeck] * a;
    sk.rest_offsets_m[J::kHead] = o[J::kHead] * a;
  }

  return sk;
}

}  // namespace

DwmSequence read_dwm_sequence(const fs::path& dir) {
  if (!fs::is_directory(dir)) {
    throw input_error(dir.string(), ": not a Dance with Melody folder (expected a directory with "
                      "skeletons.json, config.json, audio.mp3)");
  }
  DwmSequence seq;
  seq.dir = dir;
  seq.name = (dir.filename().empty() ? dir.parent_path() : dir).filename().string();
  const fs::path skel_path = dir / "skeletons.json";
  const fs::path config_path = dir / "config.json";
  seq.audio_path = dir / "audio.mp3";
  for (const fs::path& p : {skel_path, config_path, seq.audio_path}) {
    if (!fs::is_regular_file(p)) throw input_error(p.string(), ": missing file");
  }

  const nlohmann::json config = read_json_file(config_path, 512ull << 20);
  if (!config.is_object() || !config.contains("start_position") ||
      !config.contains("end_position") || !config["start_position"].is_number_integer() ||
      !config["end_position"].is_number_integer()) {
    throw input_error(config_path.string(),
                      ": expected {\"start_position\": integer, \"end_position\": integer}");
  }
  seq.start_position = config["start_position"].get<int>();
  seq.end_position = config["end_position"].get<int>();
  if (seq.start_position < 0 || seq.end_position < seq.start_position) {
    throw input_error(config_path.string(), ": start_position ", seq.start_position,
                      " and end_position ", seq.end_position, " do not form a range");
  }

  const nlohmann::json skel = read_json_file(skel_path, 512ull << 20);
  if (!skel.is_object()) throw input_error(skel_path.string(), ": expected a JSON object");
  for (const char* key : {"length", "center", "skeletons"}) {
    if (!skel.contains(key)) throw input_error(skel_path.string(), ": missing key \"", key, "\"");
  }
  const auto& centers = skel["center"];
  const auto& skeletons = skel["skeletons"];
  if (!skel["length"].is_number_integer()) {
    throw input_error(skel_path.string(), ": \"length\" is not an integer");
  }
  const long length = skel["length"].get<long>();
  if (!centers.is_array() || !skeletons.is_array()) {
    throw input_error(skel_path.string(), ": \"center\" and \"skeletons\" must be arrays");
  }
  if (static_cast<long>(centers.size()) != length || static_cast<long>(skeletons.size()) != length) {
    throw input_error(skel_path.string(), ": \"length\" is ", length, " but \"center\" has ",
                      centers.size(), " and \"skeletons\" ", skeletons.size(), " frames");
  }
  if (length < 2) throw input_error(skel_path.string(), ": fewer than 2 frames");
  seq.positions_cm.resize(static_cast<size_t>(length));
  for (size_t t = 0; t < static_cast<size_t>(length); ++t) {
    const Vec3 c = vec3_at(centers[t], skel_path, "center", t);
    const auto& frame = skeletons[t];
    if (!frame.is_array() || frame.size() != kDwmJoints) {
      throw input_error(skel_path.string(), ": skeletons frame ", t, ": expected ", kDwmJoints,
                        " points, got ", frame.is_array() ? frame.size() : 0);
    }
    for (int j = 0; j < kDwmJoints; ++j) {
      seq.positions_cm[t][j] = vec3_at(frame[j], skel_path, "skeletons", t) + c;
    }
  }
  return seq;
}

namespace {
// Centred moving average of half-width h samples, clamped at the ends.
std::vector<double> box_smooth(const std::vector<double>& x, long h) {
  const long n = static_cast<long>(x.size());
  std::vector<double> prefix(x.size() + 1, 0.0), out(x.size());
  for (long i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + x[i];
  for (long i = 0; i < n; ++i) {
    const long a = std::max(0L, i - h), b = std::min(n - 1, i + h);
    out[i] = (prefix[b + 1] - prefix[a]) / static_cast<double>(b - a + 1);
  }
  return out;
}
}  // namespace

std::vector<double> per_frame_floor_m(const motion::MotionClip& clip, double window_s, double q,
                                      double smooth_s) {
  const motion::Skeleton& sk = motion::smpl_skeleton();
  const long n = clip.num_frames();
  std::vector<double> lowest(static_cast<size_t>(n));
  for (long t = 0; t < n; ++t) {
    const auto w = motion::forward_kinematics(sk, clip.frames[t]).positions_m;
    lowest[t] = std::min({w[J::kLAnkle].y, w[J::kRAnkle].y, w[J::kLFoot].y, w[J::kRFoot].y});
  }
  const long half = std::max(1L, std::lround(0.5 * window_s * clip.fps));
  std::vector<double> floor(lowest.size());
  for (long t = 0; t < n; ++t) {
    const long a = std::max(0L, t - half), b = std::min(n - 1, t + half);
    floor[t] = percentile(std::vector<double>(lowest.begin() + a, lowest.begin() + b + 1), q);
  }
  const long h = std::lround(smooth_s * clip.fps);
  if (h > 0) floor = box_smooth(box_smooth(floor, h), h);
  return floor;
}

void RetargetOptions::validate() const {
  // A window or kernel longer than any sequence is allowed (it covers it all); 10 minutes bounds
  // the sample counts.
  if (!(floor_window_s > 0 && floor_window_s <= 600))
    throw usage_error("retarget options: floor_window_s ", floor_window_s, " is outside (0, 600]");
  if (!(floor_percentile >= 0 && floor_percentile <= 1))
    throw usage_error("retarget options: floor_percentile ", floor_percentile, " is outside [0, 1]");
  if (!(floor_smooth_s >= 0 && floor_smooth_s <= 600))
    throw usage_error("retarget options: floor_smooth_s ", floor_smooth_s, " is outside [0, 600]");
}

RetargetResult retarget_dwm(const DwmSequence& seq, const RetargetOptions& options) {
  options.validate();
  const motion::Skeleton& sk = motion::smpl_skeleton();
  RetargetResult r;
  r.clip.fps = seq.fps;
  r.clip.frames.reserve(seq.positions_cm.size());
  std::vector<Targets> tg;
  tg.reserve(seq.positions_cm.size());
  for (const DwmFrame& f : seq.positions_cm) tg.push_back(targets_of(f));
  double unused_leg = 0, unused_arm = 0;
  const motion::Skeleton ik = options.aim_at_positions && !tg.empty()
                                  ? dancer_skeleton(tg, &unused_leg, &unused_arm)
                                  : sk;
  for (const Targets& t : tg) r.clip.frames.push_back(solve_frame(ik, t, options.aim_at_positions, sk));
  r.clip.canonicalize_signs();
  r.floor_shift_per_frame_m.assign(r.clip.frames.size(), 0.0);
  if (options.floor_to_zero) {
    const auto floor = per_frame_floor_m(r.clip, options.floor_window_s, options.floor_percentile,
                                         options.floor_smooth_s);
    for (size_t t = 0; t < floor.size(); ++t) {
      r.floor_shift_per_frame_m[t] = -floor[t];
      r.clip.frames[t].root_translation_m.y -= floor[t];
    }
    const auto [lo, hi] = std::minmax_element(floor.begin(), floor.end());
    r.floor_drift_m = *hi - *lo;
    r.floor_shift_m = percentile(r.floor_shift_per_frame_m, 0.5);
    const auto after = per_frame_floor_m(r.clip, 4.0, 0.05, 0.0);
    const auto [alo, ahi] = std::minmax_element(after.begin(), after.end());
    r.residual_floor_drift_m = *ahi - *alo;
  }
  return r;
}

RetargetReport evaluate_retarget(const DwmSequence& seq, const RetargetResult& result) {
  const size_t n = std::min(seq.positions_cm.size(), result.clip.frames.size());
  RetargetReport rep;
  rep.frames = static_cast<int>(n);
  if (n == 0) return rep;

  std::vector<Targets> tg(n);
  for (size_t t = 0; t < n; ++t) tg[t] = targets_of(seq.positions_cm[t]);
  const motion::Skeleton sk = dancer_skeleton(tg, &rep.scale_leg, &rep.scale_arm);
  std::vector<double> angles, errors, errors_frame;
  angles.reserve(n * 14);
  errors.reserve(n * 15);
  for (size_t t = 0; t < n; ++t) {
    const Targets& T = tg[t];
    // Same rotations, the dancer-scaled skeleton, the root re-placed at the observed hip mid.
    motion::Pose pose = result.clip.frames[t];
    const Vec3 rest_hip_mid = (sk.rest_offsets_m[J::kLHip] + sk.rest_offsets_m[J::kRHip]) * 0.5;
    pose.root_translation_m = T.hip_mid() - motion::rotate(pose.local_rotations[0], rest_hip_mid);
    const auto w = motion::forward_kinematics(sk, pose);
    const auto& P = w.positions_m;
    const Vec3 sh_mid = (P[J::kLShoulder] + P[J::kRShoulder]) * 0.5;
    const Vec3 hip_mid = (P[J::kLHip] + P[J::kRHip]) * 0.5;
    const std::pair<Vec3, Vec3> bones[] = {
        {T.hip_l - T.hip_r, P[J::kLHip] - P[J::kRHip]},
        {T.knee_l - T.hip_l, P[J::kLKnee] - P[J::kLHip]},
        {T.knee_r - T.hip_r, P[J::kRKnee] - P[J::kRHip]},
        {T.ankle_l - T.knee_l, P[J::kLAnkle] - P[J::kLKnee]},
        {T.ankle_r - T.knee_r, P[J::kRAnkle] - P[J::kRKnee]},
        {T.toe_l - T.ankle_l, P[J::kLFoot] - P[J::kLAnkle]},
        {T.toe_r - T.ankle_r, P[J::kRFoot] - P[J::kRAnkle]},
        {T.sh_l - T.sh_r, P[J::kLShoulder] - P[J::kRShoulder]},
        {T.elbow_l - T.sh_l, P[J::kLElbow] - P[J::kLShoulder]},
        {T.elbow_r - T.sh_r, P[J::kRElbow] - P[J::kRShoulder]},
        {T.wrist_l - T.elbow_l, P[J::kLWrist] - P[J::kLElbow]},
        {T.wrist_r - T.elbow_r, P[J::kRWrist] - P[J::kRElbow]},
        {T.sh_mid() - T.hip_mid(), sh_mid - hip_mid},
        {T.head_c - T.sh_mid(), P[J::kHead] - sh_mid},
    };
    for (const auto& [a, b] : bones) angles.push_back(angle_deg(a, b));
    const std::pair<Vec3, Vec3> joints[] = {
        {T.hip_l, P[J::kLHip]},       {T.hip_r, P[J::kRHip]},       {T.knee_l, P[J::kLKnee]},
        {T.knee_r, P[J::kRKnee]},     {T.ankle_l, P[J::kLAnkle]},   {T.ankle_r, P[J::kRAnkle]},
        {T.toe_l, P[J::kLFoot]},      {T.toe_r, P[J::kRFoot]},      {T.sh_l, P[J::kLShoulder]},
        {T.sh_r, P[J::kRShoulder]},   {T.elbow_l, P[J::kLElbow]},   {T.elbow_r, P[J::kRElbow]},
        {T.wrist_l, P[J::kLWrist]},   {T.wrist_r, P[J::kRWrist]},   {T.head_c, P[J::kHead]},
    };
    for (const auto& [a, b] : joints) errors.push_back(motion::norm(a - b) * 1000.0);
    // The same rotations on a skeleton scaled to this frame's own bone lengths: what is left
    // is the solver's error, without the data's bone-length jitter.
    double unused_leg = 0, unused_arm = 0;
    const motion::Skeleton fk = dancer_skeleton({T}, &unused_leg, &unused_arm);
    motion::Pose pf = result.clip.frames[t];
    pf.root_translation_m = T.hip_mid() - motion::rotate(pf.local_rotations[0],
                                                        (fk.rest_offsets_m[J::kLHip] + fk.rest_offsets_m[J::kRHip]) * 0.5);
    const auto wf = motion::forward_kinematics(fk, pf);
    const auto& Q = wf.positions_m;
    const std::pair<Vec3, Vec3> joints_f[] = {
        {T.hip_l, Q[J::kLHip]},       {T.hip_r, Q[J::kRHip]},       {T.knee_l, Q[J::kLKnee]},
        {T.knee_r, Q[J::kRKnee]},     {T.ankle_l, Q[J::kLAnkle]},   {T.ankle_r, Q[J::kRAnkle]},
        {T.toe_l, Q[J::kLFoot]},      {T.toe_r, Q[J::kRFoot]},      {T.sh_l, Q[J::kLShoulder]},
        {T.sh_r, Q[J::kRShoulder]},   {T.elbow_l, Q[J::kLElbow]},   {T.elbow_r, Q[J::kRElbow]},
        {T.wrist_l, Q[J::kLWrist]},   {T.wrist_r, Q[J::kRWrist]},   {T.head_c, Q[J::kHead]},
    };
    for (const auto& [a, b] : joints_f) errors_frame.push_back(motion::norm(a - b) * 1000.0);
  }
  rep.mean_position_error_frame_scaled_mm = mean_of(errors_frame);
  const size_t nb = std::size(kBoneNames), nj = std::size(kJointNames);
  rep.bone_angle_deg.assign(nb, 0.0);
  rep.joint_error_mm.assign(nj, 0.0);
  for (size_t i = 0; i < angles.size(); ++i) rep.bone_angle_deg[i % nb] += angles[i] / static_cast<double>(n);
  for (size_t i = 0; i < errors.size(); ++i) rep.joint_error_mm[i % nj] += errors[i] / static_cast<double>(n);
  rep.mean_bone_angle_deg = mean_of(angles);
  rep.p95_bone_angle_deg = percentile(angles, 0.95);
  rep.mean_position_error_mm = mean_of(errors);
  rep.p95_position_error_mm = percentile(errors, 0.95);
  return rep;
}

motion::MotionClip read_dwm_motion(const fs::path& dir, const RetargetOptions& options) {
  options.validate();
  return retarget_dwm(read_dwm_sequence(dir), options).clip;
}

}  // namespace df::data

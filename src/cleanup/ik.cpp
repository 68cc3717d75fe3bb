#include "cleanup/ik.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "motion/skeleton.h"

namespace df::cleanup {

using motion::Quat;
using motion::Vec3;

namespace {

// The leg's geometry in the hip's frame for a knee swing S: thigh u (hip -> knee) and the shin
// w = S * (knee -> ankle offset); with the knee at R_x(phi) S the hip-ankle distance is
// d(phi)^2 = |u|^2 + |w|^2 + 2 (A + B cos phi + C sin phi).
struct LegGeometry {
  double base = 0;  // |u|^2 + |w|^2 + 2 A
  double r = 0;     // hypot(B, C)
  double alpha = 0; // atan2(C, B): the flexion of the largest reach
  Vec3 u, w;
};

LegGeometry leg_geometry(const Leg& leg, const Quat& swing) {
  const auto& sk = motion::smpl_skeleton();
  LegGeometry g;
  g.u = sk.rest_offsets_m[leg.knee];
  g.w = motion::rotate(swing, sk.rest_offsets_m[leg.ankle]);
  const double a = g.u.x * g.w.x, b = g.u.y * g.w.y + g.u.z * g.w.z, c = g.u.z * g.w.y - g.u.y * g.w.z;
  g.base = motion::dot(g.u, g.u) + motion::dot(g.w, g.w) + 2 * a;
  g.r = std::hypot(b, c);
  g.alpha = std::atan2(c, b);
  return g;
}

double distance_at(const LegGeometry& g, double phi) {
  return std::sqrt(std::max(0.0, g.base + 2 * g.r * std::cos(phi - g.alpha)));
}

double wrap_pi(double a) { return std::remainder(a, 2 * M_PI); }

Reach reach_of(const LegGeometry& g, const LegIkOptions& o) {
  const double lo = o.min_flexion_rad, hi = o.max_flexion_rad;
  const double d_lo = distance_at(g, lo), d_hi = distance_at(g, hi);
  Reach r;
  const double a = wrap_pi(g.alpha), opp = wrap_pi(g.alpha + M_PI);
  r.max_m = (a >= lo && a <= hi) ? distance_at(g, a) : std::max(d_lo, d_hi);
  r.min_m = (opp >= lo && opp <= hi) ? distance_at(g, opp) : std::min(d_lo, d_hi);
  return r;
}

}  // namespace

KneeAngles knee_angles(const Quat& q_in) {
  Quat q = motion::normalized(q_in);
  KneeAngles k;
  // Swing-twist about x (ref: e.g. Dobrowolski 2015, "Swing-twist decomposition in Clifford
  // algebra"): the twist is q's projection on x; q = twist * swing.
  const double n = std::hypot(q.x, q.w);
  Quat twist = n > 1e-12 ? Quat{q.x / n, 0, 0, q.w / n} : Quat::identity();
  if (twist.w < 0) twist = motion::negated(twist);
  k.flexion_rad = 2 * std::atan2(twist.x, twist.w);
  k.swing = motion::normalized(motion::conjugate(twist) * q);
  return k;
}

Quat knee_rotation(double flexion_rad, const Quat& swing) {
  return motion::from_axis_angle(Vec3{1, 0, 0}, flexion_rad) * swing;
}

Quat limit_knee(const Quat& local_knee, double min_flexion_rad, double max_flexion_rad, double max_swing_rad) {
  KneeAngles k = knee_angles(local_knee);
  const double flex = std::clamp(k.flexion_rad, min_flexion_rad, max_flexion_rad);
  Quat s = k.swing;
  if (s.w < 0) s = motion::negated(s);
  const double swing_angle = 2 * std::acos(std::clamp(s.w, -1.0, 1.0));
  if (swing_angle > max_swing_rad) s = motion::slerp(Quat::identity(), s, max_swing_rad / swing_angle);
  if (flex == k.flexion_rad && swing_angle <= max_swing_rad) return local_knee;
  return knee_rotation(flex, s);
}

void LegIkOptions::validate() const {
  if (!(min_flexion_rad >= -M_PI && min_flexion_rad < max_flexion_rad && max_flexion_rad <= M_PI)) {
    throw usage_error("leg IK options: min_flexion_rad ", min_flexion_rad, ", max_flexion_rad ", max_flexion_rad,
                      " must satisfy -pi <= min < max <= pi");
  }
  if (!(max_extension > 0 && max_extension <= 1))
    throw usage_error("leg IK options: max_extension ", max_extension, " is outside (0, 1]");
}

Reach leg_reach(const motion::Pose& pose, const Leg& leg, const LegIkOptions& options) {
  options.validate();
  return reach_of(leg_geometry(leg, knee_angles(pose.local_rotations[leg.knee]).swing), options);
}

LegIkResult solve_leg(motion::Pose& pose, const Leg& leg, const Vec3& target, const Quat* ankle_world_rotation,
                      const LegIkOptions& o) {
  o.validate();
  const auto& sk = motion::smpl_skeleton();
  const auto wp = motion::forward_kinematics(sk, pose);
  const Vec3 hip = wp.positions_m[leg.hip];
  const Quat parent_world = wp.rotations[sk.parents[leg.hip]];

  // 1. Knee: the flexion about the hinge axis that gives the hip-target distance.
  const KneeAngles cur = knee_angles(pose.local_rotations[leg.knee]);
  const LegGeometry g = leg_geometry(leg, cur.swing);
  const Reach reach = reach_of(g, o);
  const double want = std::clamp(motion::norm(target - hip), reach.min_m, std::max(reach.min_m, o.max_extension * reach.max_m));
  double flex = cur.flexion_rad;
  if (g.r > 1e-12) {
    const double k = std::clamp((want * want - g.base) / (2 * g.r), -1.0, 1.0);
    const double ac = std::acos(k);
    double best = flex, best_err = 1e300;
    for (double cand : {g.alpha + ac, g.alpha - ac}) {
      const double c = std::clamp(wrap_pi(cand), o.min_flexion_rad, o.max_flexion_rad);
      const double err = std::abs(distance_at(g, c) - want) * 1e3 + std::abs(c - cur.flexion_rad) * 1e-6;
      if (err < best_err) best_err = err, best = c;
    }
    flex = best;
  }
  const Quat knee_local = knee_rotation(flex, cur.swing);
  pose.local_rotations[leg.knee] = knee_local;

  // 2. Hip: the smallest rotation that aims the hip-ankle line at the target (keeps the bend plane
  // as far as a shortest arc can).
  const Vec3 ankle_in_hip = g.u + motion::rotate(knee_local, sk.rest_offsets_m[leg.ankle]);
  Quat hip_world = parent_world * pose.local_rotations[leg.hip];
  const Vec3 cur_dir = motion::rotate(hip_world, ankle_in_hip);
  const Vec3 want_dir = target - hip;
  if (motion::norm(want_dir) > 1e-9 && motion::norm(cur_dir) > 1e-9) {
    hip_world = motion::normalized(motion::rotation_between(cur_dir, want_dir) * hip_world);
    pose.local_rotations[leg.hip] = motion::normalized(motion::conjugate(parent_world) * hip_world);
  }
  // 3. Foot orientation.
  if (ankle_world_rotation) {
    const Quat knee_world = hip_world * knee_local;
    pose.local_rotations[leg.ankle] = motion::normalized(motion::conjugate(knee_world) * *ankle_world_rotation);
  }
  LegIkResult r;
  const Vec3 ankle = hip + motion::rotate(hip_world, ankle_in_hip);
  r.residual_m = motion::norm(ankle - target);
  r.reached = r.residual_m < 1e-6;
  return r;
}

}  // namespace df::cleanup

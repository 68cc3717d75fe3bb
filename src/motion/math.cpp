#include "motion/math.h"

#include <algorithm>

namespace df::motion {

Quat normalized(const Quat& q) {
  const double n = norm(q);
  if (!(n > 0) || !std::isfinite(n)) return Quat::identity();
  return {q.x / n, q.y / n, q.z / n, q.w / n};
}

Quat inverse(const Quat& q) {
  const double n2 = dot(q, q);
  return {-q.x / n2, -q.y / n2, -q.z / n2, q.w / n2};
}

Vec3 rotate(const Quat& q, const Vec3& v) {
  // v' = v + 2w (u x v) + 2 u x (u x v), u = (x, y, z)
  const Vec3 u{q.x, q.y, q.z};
  const Vec3 t = cross(u, v) * 2.0;
  return v + t * q.w + cross(u, t);
}

Quat slerp(const Quat& a, const Quat& b_in, double t) {
  Quat b = b_in;
  double c = dot(a, b);
  if (c < 0) { b = negated(b); c = -c; }
  if (c > 0.9995) {  // nearly parallel: normalised lerp is exact to double precision here
    return normalized({a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.z + (b.z - a.z) * t,
                       a.w + (b.w - a.w) * t});
  }
  const double theta = std::acos(std::clamp(c, -1.0, 1.0));
  const double s = std::sin(theta);
  const double wa = std::sin((1 - t) * theta) / s, wb = std::sin(t * theta) / s;
  return {a.x * wa + b.x * wb, a.y * wa + b.y * wb, a.z * wa + b.z * wb, a.w * wa + b.w * wb};
}

double angle_between(const Quat& a, const Quat& b) {
  const double c = std::min(1.0, std::abs(dot(normalized(a), normalized(b))));
  return 2.0 * std::acos(c);
}

Quat from_axis_angle(const Vec3& axis, double angle_rad) {
  const Vec3 n = normalized(axis);
  const double s = std::sin(angle_rad / 2);
  return {n.x * s, n.y * s, n.z * s, std::cos(angle_rad / 2)};
}

Quat from_axis_angle(const Vec3& aa) {
  const double angle = norm(aa);
  if (angle < 1e-12) {
    // First-order expansion keeps tiny rotations exact-ish and avoids 0/0.
    return normalized({aa.x / 2, aa.y / 2, aa.z / 2, 1.0});
  }
  return from_axis_angle(aa / angle, angle);
}

Vec3 to_axis_angle(const Quat& q_in) {
  Quat q = normalized(q_in);
  if (q.w < 0) q = negated(q);
  const Vec3 u{q.x, q.y, q.z};
  const double s = norm(u);
  if (s < 1e-12) return u * 2.0;
  const double angle = 2.0 * std::atan2(s, q.w);
  return u * (angle / s);
}

Mat3 to_matrix(const Quat& q) {
  const double x = q.x, y = q.y, z = q.z, w = q.w;
  return {{{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
           {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
           {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}}};
}

Quat from_matrix(const Mat3& m) {
  const double tr = m[0][0] + m[1][1] + m[2][2];
  Quat q;
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    q = {(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s};
  } else if (m[0][0] > m[1][1] && m[0][0] > m[2][2]) {
    const double s = std::sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2;
    q = {0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s};
  } else if (m[1][1] > m[2][2]) {
    const double s = std::sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2;
    q = {(m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s};
  } else {
    const double s = std::sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2;
    q = {(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s, (m[1][0] - m[0][1]) / s};
  }
  return normalized(q);
}

Quat rotation_between(const Vec3& from_in, const Vec3& to_in) {
  const Vec3 from = normalized(from_in), to = normalized(to_in);
  const double c = dot(from, to);
  if (c < -1.0 + 1e-12) {
    // Opposite: any axis perpendicular to `from`.
    Vec3 axis = cross(from, Vec3{1, 0, 0});
    if (norm(axis) < 1e-6) axis = cross(from, Vec3{0, 1, 0});
    return from_axis_angle(axis, M_PI);
  }
  const Vec3 a = cross(from, to);
  return normalized({a.x, a.y, a.z, 1.0 + c});
}

void canonicalize_signs(std::span<Quat> seq) {
  for (size_t i = 1; i < seq.size(); ++i) {
    if (dot(seq[i - 1], seq[i]) < 0) seq[i] = negated(seq[i]);
  }
}

}  // namespace df::motion

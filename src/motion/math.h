// Vectors and unit quaternions (x, y, z, w), the rotation maths animation needs.
// Conventions (docs/DESIGN.md §2): right-handed, y up, metres; q * v rotates v by q; the product
// a * b applies b first, then a (world = parent_world * local).
#pragma once

#include <array>
#include <cmath>
#include <span>
#include <vector>

namespace df::motion {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  Vec3 operator/(double s) const { return {x / s, y / s, z / s}; }
  Vec3 operator-() const { return {-x, -y, -z}; }
  Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  bool operator==(const Vec3&) const = default;
};

inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalized(const Vec3& a) { double n = norm(a); return n > 0 ? a / n : Vec3{}; }
inline bool is_finite(const Vec3& a) {
  return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}

// Row-major 3x3 rotation matrix: m[r][c].
using Mat3 = std::array<std::array<double, 3>, 3>;

struct Quat {
  double x = 0, y = 0, z = 0, w = 1;
  static Quat identity() { return {0, 0, 0, 1}; }
  bool operator==(const Quat&) const = default;
};

inline Quat operator*(const Quat& a, const Quat& b) {
  // Hamilton product. ref: Shoemake 1985, "Animating rotation with quaternion curves".
  return {a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
          a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
}
inline double dot(const Quat& a, const Quat& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w;
}
inline Quat conjugate(const Quat& q) { return {-q.x, -q.y, -q.z, q.w}; }
inline Quat negated(const Quat& q) { return {-q.x, -q.y, -q.z, -q.w}; }
inline double norm(const Quat& q) { return std::sqrt(dot(q, q)); }
// Normalises; the zero quaternion becomes the identity.
Quat normalized(const Quat& q);
// Inverse of any non-zero quaternion (the conjugate for unit ones).
Quat inverse(const Quat& q);
inline bool is_finite(const Quat& q) {
  return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z) && std::isfinite(q.w);
}

// Rotates v by the unit quaternion q (q v q*).
Vec3 rotate(const Quat& q, const Vec3& v);

// Spherical linear interpolation along the shorter arc, t in [0, 1].
Quat slerp(const Quat& a, const Quat& b, double t);

// Angle in radians between two unit rotations (0..pi), sign-insensitive.
double angle_between(const Quat& a, const Quat& b);

// Axis-angle vector (axis * angle, radians), as SMPL / AIST++ store it.
Quat from_axis_angle(const Vec3& axis_angle_rad);
Vec3 to_axis_angle(const Quat& q);  // angle in [0, pi]
Quat from_axis_angle(const Vec3& axis, double angle_rad);

// Rotation matrices. to_matrix expects a unit quaternion; from_matrix expects an orthonormal
// matrix with det +1 (ref: Shepperd 1978, the numerically stable branch choice).
Mat3 to_matrix(const Quat& q);
Quat from_matrix(const Mat3& m);

// The rotation that takes unit direction `from` to unit direction `to` along the shortest arc.
Quat rotation_between(const Vec3& from, const Vec3& to);

// Sign canonicalisation along time (docs/DESIGN.md §2): flips each quaternion so that its dot with
// the previous one is >= 0. The first keeps its sign (w >= 0 is not forced).
void canonicalize_signs(std::span<Quat> sequence);

}  // namespace df::motion

#include "motion/euler.h"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace df::motion {

std::optional<EulerOrder> parse_euler_order(std::string_view text) {
  if (text.size() != 3) return std::nullopt;
  EulerOrder o{};
  for (int i = 0; i < 3; ++i) {
    const char c = static_cast<char>(std::tolower(static_cast<unsigned char>(text[i])));
    if (c < 'x' || c > 'z') return std::nullopt;
    o[i] = c - 'x';
  }
  if (o[0] == o[1] || o[1] == o[2] || o[0] == o[2]) return std::nullopt;
  return o;
}

Quat from_euler(const std::array<double, 3>& angles_rad, const EulerOrder& order) {
  Quat q = Quat::identity();
  for (int i = 0; i < 3; ++i) {
    Vec3 axis{};
    (order[i] == 0 ? axis.x : order[i] == 1 ? axis.y : axis.z) = 1.0;
    q = q * from_axis_angle(axis, angles_rad[i]);
  }
  return normalized(q);
}

std::array<double, 3> to_euler(const Quat& q, const EulerOrder& order) {
  // ref: derived from R = Ra(a0) Rb(a1) Rc(a2) with (a, b, c) = order and s = +1 for the even
  // permutations of xyz (XYZ, YZX, ZXY), -1 for the odd ones; for ZYX this is
  // KosukeFukazawa/smpl2bvh utils/quat.py to_euler('zyx') (../shared/docs/SPECS.md §5.2).
  const Mat3 m = to_matrix(normalized(q));
  const int i = order[0], j = order[1], k = order[2];
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const double sin_b = std::clamp(s * m[i][k], -1.0, 1.0);
  std::array<double, 3> a{};
  a[1] = std::asin(sin_b);
  if (std::abs(sin_b) < 1.0 - 1e-12) {
    a[0] = std::atan2(-s * m[j][k], m[k][k]);
    a[2] = std::atan2(-s * m[i][j], m[i][i]);
  } else {
    // Gimbal lock: R = Ra(a0) Rb(+-pi/2) with a2 = 0; column b of R is Ra applied to e_b.
    a[2] = 0.0;
    a[0] = std::atan2(s * m[k][j], m[j][j]);
  }
  return a;
}

}  // namespace df::motion

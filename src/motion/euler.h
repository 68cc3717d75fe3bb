// Euler angles in any of the six Tait-Bryan orders, as BVH channels list them.
// Convention (../shared/docs/SPECS.md §5.2): for the order "ZYX" the rotation is R = Rz(a0) * Ry(a1) * Rx(a2),
// axis rotations multiplied in the listed order with column vectors (intrinsic rotations in the
// listed order). Angles in radians.
#pragma once

#include <array>
#include <optional>
#include <string_view>

#include "motion/math.h"

namespace df::motion {

// Axis indices 0 = x, 1 = y, 2 = z, in the listed order; the three must differ.
using EulerOrder = std::array<int, 3>;

// "XYZ", "zyx", ... (case-insensitive); nullopt when not a Tait-Bryan order.
std::optional<EulerOrder> parse_euler_order(std::string_view text);

// The rotation R = R_{order[0]}(angles[0]) * R_{order[1]}(angles[1]) * R_{order[2]}(angles[2]).
Quat from_euler(const std::array<double, 3>& angles_rad, const EulerOrder& order);

// Angles with from_euler(to_euler(q, o), o) == q as rotations. The middle angle is in
// [-pi/2, pi/2], the others in (-pi, pi]; at gimbal lock (middle angle +-pi/2) the last is 0.
std::array<double, 3> to_euler(const Quat& q, const EulerOrder& order);

}  // namespace df::motion

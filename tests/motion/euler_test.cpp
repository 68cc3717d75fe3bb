#include "motion/euler.h"

#include <gtest/gtest.h>

#include <random>

#include "test_util.h"

using namespace df::motion;
using df::test::same_rotation;

namespace {
const char* kOrders[] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};
Quat axis_rot(int axis, double a) {
  Vec3 v{};
  (axis == 0 ? v.x : axis == 1 ? v.y : v.z) = 1;
  return from_axis_angle(v, a);
}
}  // namespace

TEST(euler_test, parses_the_six_tait_bryan_orders_only) {
  for (const char* o : kOrders) EXPECT_TRUE(parse_euler_order(o).has_value()) << o;
  EXPECT_EQ(*parse_euler_order("zyx"), (EulerOrder{2, 1, 0}));
  EXPECT_FALSE(parse_euler_order("XYX").has_value());
  EXPECT_FALSE(parse_euler_order("XY").has_value());
  EXPECT_FALSE(parse_euler_order("ABC").has_value());
}

TEST(euler_test, from_euler_multiplies_axis_rotations_in_listed_order) {
  const auto o = *parse_euler_order("ZYX");
  const Quat q = from_euler({0.3, -0.7, 1.1}, o);
  EXPECT_TRUE(same_rotation(q, axis_rot(2, 0.3) * axis_rot(1, -0.7) * axis_rot(0, 1.1), 1e-12));
}

TEST(euler_test, zyx_matches_the_smpl2bvh_formula) {
  // ref: ../shared/docs/SPECS.md §5.2: z = atan2(2(wz+xy), 1-2(y^2+z^2)), y = asin(2(wy-zx)),
  // x = atan2(2(wx+yz), 1-2(x^2+y^2)).
  std::mt19937 rng(4);
  std::normal_distribution<double> n;
  for (int i = 0; i < 100; ++i) {
    const Quat q = normalized(Quat{n(rng), n(rng), n(rng), n(rng)});
    const auto a = to_euler(q, {2, 1, 0});
    const double z = std::atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z));
    const double y = std::asin(std::clamp(2 * (q.w * q.y - q.z * q.x), -1.0, 1.0));
    const double x = std::atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y));
    EXPECT_NEAR(a[0], z, 1e-9);
    EXPECT_NEAR(a[1], y, 1e-9);
    EXPECT_NEAR(a[2], x, 1e-9);
  }
}

TEST(euler_test, round_trips_in_every_order_including_gimbal_lock) {
  std::mt19937 rng(9);
  std::normal_distribution<double> n;
  for (const char* name : kOrders) {
    const auto o = *parse_euler_order(name);
    for (int i = 0; i < 200; ++i) {
      const Quat q = normalized(Quat{n(rng), n(rng), n(rng), n(rng)});
      const auto a = to_euler(q, o);
      EXPECT_LE(std::abs(a[1]), M_PI / 2 + 1e-12);
      EXPECT_TRUE(same_rotation(from_euler(a, o), q, 1e-9)) << name;
    }
    for (double mid : {M_PI / 2, -M_PI / 2}) {
      const Quat q = from_euler({0.4, mid, -0.9}, o);
      const auto a = to_euler(q, o);
      EXPECT_TRUE(same_rotation(from_euler(a, o), q, 1e-6)) << name << " gimbal " << mid;
    }
  }
}

#include "motion/math.h"

#include <gtest/gtest.h>

#include <random>

#include "test_util.h"

using namespace df::motion;
using df::test::near;
using df::test::same_rotation;

namespace {
Quat random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return normalized(Quat{n(rng), n(rng), n(rng), n(rng)});
}
}  // namespace

TEST(quat_test, product_composes_rotations) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Quat a = random_unit(rng), b = random_unit(rng);
    const Vec3 v{0.3, -1.2, 0.7};
    EXPECT_TRUE(near(rotate(a * b, v), rotate(a, rotate(b, v)), 1e-12));
  }
}

TEST(quat_test, quarter_turn_about_y_takes_z_to_x) {
  const Quat q = from_axis_angle(Vec3{0, 1, 0}, M_PI / 2);
  EXPECT_TRUE(near(rotate(q, Vec3{0, 0, 1}), Vec3{1, 0, 0}, 1e-12));
}

TEST(quat_test, inverse_undoes) {
  std::mt19937 rng(2);
  for (int i = 0; i < 100; ++i) {
    const Quat a = random_unit(rng);
    EXPECT_TRUE(same_rotation(a * inverse(a), Quat::identity(), 1e-12));
    const Quat s{a.x * 3, a.y * 3, a.z * 3, a.w * 3};  // inverse of a non-unit quaternion
    EXPECT_TRUE(same_rotation(s * inverse(s), Quat::identity(), 1e-12));
  }
}

TEST(quat_test, axis_angle_round_trips) {
  std::mt19937 rng(3);
  for (int i = 0; i < 1000; ++i) {
    const Quat a = random_unit(rng);
    EXPECT_TRUE(same_rotation(from_axis_angle(to_axis_angle(a)), a, 1e-10));
  }
  std::uniform_real_distribution<double> u(-3.1, 3.1);
  for (int i = 0; i < 1000; ++i) {
    Vec3 aa{u(rng), u(rng), u(rng)};
    if (norm(aa) >= M_PI) aa = aa * (3.0 / norm(aa));
    EXPECT_TRUE(near(to_axis_angle(from_axis_angle(aa)), aa, 1e-10));
  }
  EXPECT_TRUE(near(to_axis_angle(from_axis_angle(Vec3{1e-14, 0, 0})), Vec3{1e-14, 0, 0}, 1e-20));
}

TEST(quat_test, matrix_round_trips_in_every_branch) {
  std::mt19937 rng(4);
  for (int i = 0; i < 1000; ++i) {
    const Quat a = random_unit(rng);
    EXPECT_TRUE(same_rotation(from_matrix(to_matrix(a)), a, 1e-10));
  }
  // Near-180-degree rotations exercise the non-trace branches.
  for (Vec3 axis : {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}, Vec3{1, 1, 0}}) {
    const Quat a = from_axis_angle(axis, M_PI - 1e-9);
    EXPECT_TRUE(same_rotation(from_matrix(to_matrix(a)), a, 1e-8));
  }
  // The matrix rotates vectors as the quaternion does.
  const Quat a = random_unit(rng);
  const Mat3 m = to_matrix(a);
  const Vec3 v{0.2, 0.5, -0.9};
  const Vec3 mv{m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
  EXPECT_TRUE(near(mv, rotate(a, v), 1e-12));
}

TEST(quat_test, slerp_ends_midpoint_and_short_arc) {
  const Quat a = Quat::identity();
  const Quat b = from_axis_angle(Vec3{0, 0, 1}, 1.0);
  EXPECT_TRUE(same_rotation(slerp(a, b, 0), a, 1e-12));
  EXPECT_TRUE(same_rotation(slerp(a, b, 1), b, 1e-12));
  EXPECT_TRUE(same_rotation(slerp(a, b, 0.5), from_axis_angle(Vec3{0, 0, 1}, 0.5), 1e-12));
  // -b is the same rotation: slerp takes the short way.
  EXPECT_TRUE(same_rotation(slerp(a, negated(b), 0.5), from_axis_angle(Vec3{0, 0, 1}, 0.5), 1e-12));
  EXPECT_NEAR(angle_between(a, b), 1.0, 1e-12);
}

TEST(quat_test, rotation_between_directions) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n;
  for (int i = 0; i < 200; ++i) {
    const Vec3 a = normalized(Vec3{n(rng), n(rng), n(rng)});
    const Vec3 b = normalized(Vec3{n(rng), n(rng), n(rng)});
    EXPECT_TRUE(near(rotate(rotation_between(a, b), a), b, 1e-10));
  }
  EXPECT_TRUE(near(rotate(rotation_between(Vec3{0, 1, 0}, Vec3{0, -1, 0}), Vec3{0, 1, 0}),
                   Vec3{0, -1, 0}, 1e-10));
}

TEST(quat_test, canonicalize_signs_makes_neighbours_agree) {
  std::vector<Quat> seq;
  for (int i = 0; i < 50; ++i) {
    Quat q = from_axis_angle(Vec3{0, 1, 0}, 0.2 * i);
    seq.push_back(i % 3 == 1 ? negated(q) : q);
  }
  auto before = seq;
  canonicalize_signs(seq);
  for (size_t i = 1; i < seq.size(); ++i) EXPECT_GE(dot(seq[i - 1], seq[i]), 0.0);
  for (size_t i = 0; i < seq.size(); ++i) EXPECT_TRUE(same_rotation(seq[i], before[i], 1e-15));
  EXPECT_EQ(seq[0], before[0]);
}

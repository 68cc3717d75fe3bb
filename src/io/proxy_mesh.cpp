// The proxy figure of our exports (io/proxy_mesh.h).
#include "io/proxy_mesh.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "motion/skeleton.h"

namespace df::io {

using motion::kNumJoints;
using motion::Vec3;

namespace {

void add_box(ProxyMesh& m, const Vec3& a, const Vec3& b, double width, int joint) {
  const Vec3 d = motion::normalized(b - a);
  Vec3 ref = std::abs(d.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
  const Vec3 u = motion::normalized(motion::cross(d, ref)) * (width / 2);
  const Vec3 v = motion::normalized(motion::cross(d, u)) * (width / 2);
  Vec3 c[8];
  for (int i = 0; i < 8; ++i) {
    c[i] = ((i & 4) ? b : a) + ((i & 1) ? u : -u) + ((i & 2) ? v : -v);
  }
  const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  const Vec3 centre = (a + b) * 0.5;
  for (const auto& f : faces) {
    const Vec3 n = motion::normalized(motion::cross(c[f[1]] - c[f[0]], c[f[2]] - c[f[0]]));
    const Vec3 face_centre = (c[f[0]] + c[f[2]]) * 0.5;
    const bool outward = motion::dot(n, face_centre - centre) > 0;
    const auto base = static_cast<std::uint16_t>(m.positions.size() / 3);
    for (int k = 0; k < 4; ++k) {
      const Vec3& p = c[f[k]];
      const Vec3 nn = outward ? n : -n;
      m.positions.insert(m.positions.end(), {float(p.x), float(p.y), float(p.z)});
      m.normals.insert(m.normals.end(), {float(nn.x), float(nn.y), float(nn.z)});
      m.joints.insert(m.joints.end(), {std::uint8_t(joint), 0, 0, 0});
      m.weights.insert(m.weights.end(), {1.f, 0.f, 0.f, 0.f});
    }
    if (outward) {
      m.indices.insert(m.indices.end(), {base, std::uint16_t(base + 1), std::uint16_t(base + 2), base,
                                         std::uint16_t(base + 2), std::uint16_t(base + 3)});
    } else {
      m.indices.insert(m.indices.end(), {base, std::uint16_t(base + 2), std::uint16_t(base + 1), base,
                                         std::uint16_t(base + 3), std::uint16_t(base + 2)});
    }
  }
}

}  // namespace

ProxyMesh proxy_mesh() {
  const auto& sk = motion::smpl_skeleton();
  const auto rest = sk.rest_positions_m();
  std::array<bool, kNumJoints> has_child{};
  ProxyMesh m;
  for (int j = 1; j < kNumJoints; ++j) {
    const int p = sk.parents[j];
    has_child[p] = true;
    const double len = motion::norm(sk.rest_offsets_m[j]);
    add_box(m, rest[p], rest[j], std::clamp(0.3 * len, 0.03, 0.07), p);
  }
  for (int j = 1; j < kNumJoints; ++j) {
    if (has_child[j]) continue;
    const Vec3 tip = rest[j] + sk.rest_offsets_m[j] * (j == 15 ? 1.5 : 0.5);  // a taller head
    const double len = motion::norm(tip - rest[j]);
    add_box(m, rest[j], tip, std::clamp(0.8 * len, 0.04, j == 15 ? 0.16 : 0.09), j);
  }
  return m;
}


}  // namespace df::io

// The proxy figure the writers skin to the SMPL skeleton (the SMPL mesh is licence-restricted):
// a box per bone from each parent joint to its child, skinned rigidly (weight 1) to the parent,
// plus a tip box on each leaf joint (feet, hands, a larger head), in the rest pose, metres.
// 28 boxes of 6 faces x 4 vertices (672 vertices); boxes 0-22 are the bones of joints 1-23 in
// SMPL order, then the tips of the leaf joints in SMPL order.
#pragma once

#include <cstdint>
#include <vector>

namespace df::io {

struct ProxyMesh {
  std::vector<float> positions, normals, weights;  // xyz, xyz, 4 weights per vertex
  std::vector<std::uint8_t> joints;                // 4 joint indices per vertex (the first has weight 1)
  std::vector<std::uint16_t> indices;              // triangles, counter-clockwise outside
};

ProxyMesh proxy_mesh();

}  // namespace df::io

// validate() of the writers' options (io/formats.h, io/motion_io.h).
#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "io/formats.h"
#include "io/motion_io.h"

namespace df::io {

namespace {

void check_rig(motion::Rig rig, const char* options) {
  if (std::find(motion::kRigs.begin(), motion::kRigs.end(), rig) == motion::kRigs.end()) {
    throw usage_error(options, ": rig ", static_cast<int>(rig), " is not one of smpl, mixamo, unreal, unity");
  }
}

}  // namespace

void WriteOptions::validate() const {
  if (fps != 0 && !(fps > 0 && fps <= 1000)) {
    throw usage_error("write options: fps ", fps, " is not 0 (keep the clip's rate) or in (0, 1000] (--fps)");
  }
  check_rig(rig, "write options");
}

void GltfOptions::validate() const { check_rig(rig, "glTF options"); }

void BvhOptions::validate() const { check_rig(rig, "BVH options"); }

void FbxOptions::validate() const {
  if (root_name.empty()) throw usage_error("FBX options: root_name must not be empty");
  // zlib's levels: -1 (its default), 0 (stored) to 9.
  if (zlib_level < -1 || zlib_level > 9) throw usage_error("FBX options: zlib_level ", zlib_level, " is not in [-1, 9]");
  check_rig(rig, "FBX options");
}

}  // namespace df::io

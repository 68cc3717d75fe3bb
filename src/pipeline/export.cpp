#include "pipeline/export.h"

#include <string>

#include "base/error.h"
#include "base/file.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "motion/keyframes.h"

namespace df::pipeline {

OutKind out_kind(const std::filesystem::path& p) {
  const std::string e = lower_extension(p);
  if (e == "glb" || e == "gltf") return OutKind::kGltf;
  if (e == "bvh") return OutKind::kBvh;
  if (e == "fbx") return OutKind::kFbx;
  if (e == "json") return OutKind::kJson;
  throw usage_error("output '", p.string(), "': unknown extension (use .glb, .gltf, .fbx, .bvh or .json)");
}

void write_output(const Dance& d, const std::filesystem::path& path, const ExportOptions& options) {
  switch (out_kind(path)) {
    case OutKind::kGltf:
      // What is written: the curves' own CUBICSPLINE keys (--no-cleanup; exact, or on a beat
      // pulse within 0.2 mm: curves::Curves::to_keyframes), or, for the
      // cleaned motion (a dense motion: the cleaned samples at --fps), LINEAR keys at every
      // frame, the same keys as --bake and the same frames as the .bvh (docs/CLEANUP.md).
      if (d.frames_model || options.bake || d.cleanup)
        io::write_gltf(path, d.dense, io::GltfOptions{options.rig});  // one track in memory at a time
      else
        io::write_gltf(path, d.curves->to_keyframes(), io::GltfOptions{options.rig});
      break;
    case OutKind::kBvh:
    case OutKind::kFbx: {  // LINEAR keys at every frame of --fps, the frames of the .bvh
      io::WriteOptions w;
      w.rig = options.rig;
      io::write_motion(path, d.dense, w);
      break;
    }
    case OutKind::kJson:
      if (d.frames_model)
        io::write_motion(path, d.dense);
      else
        io::write_curves_json(path, d.curves->raw());
      break;
  }
}

}  // namespace df::pipeline

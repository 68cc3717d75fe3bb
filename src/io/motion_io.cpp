#include "io/motion_io.h"

#include <algorithm>
#include <cctype>

#include "base/error.h"
#include "base/file.h"
#include "io/curves_json.h"
#include "io/formats.h"

namespace df::io {

MotionFormat parse_motion_format(std::string_view name_in) {
  std::string name(name_in);
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  if (name == "json") return MotionFormat::kJson;
  if (name == "bvh") return MotionFormat::kBvh;
  if (name == "glb") return MotionFormat::kGlb;
  if (name == "gltf") return MotionFormat::kGltf;
  if (name == "phantomdance" || name == "pd") return MotionFormat::kPhantomDance;
  if (name == "aist" || name == "aist++" || name == "pkl") return MotionFormat::kAist;
  if (name == "dwm") return MotionFormat::kDwm;
  throw usage_error("unknown motion format \"", name_in,
                    "\" (one of json, bvh, glb, gltf, phantomdance, aist, dwm)");
}

MotionFormat format_from_path(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return MotionFormat::kDwm;
  const std::string ext = lower_extension(path);
  if (ext == "json") return MotionFormat::kJson;
  if (ext == "bvh") return MotionFormat::kBvh;
  if (ext == "glb") return MotionFormat::kGlb;
  if (ext == "gltf") return MotionFormat::kGltf;
  if (ext == "pkl") return MotionFormat::kAist;
  throw usage_error(path.string(), ": cannot tell the motion format from the extension \".", ext,
                    "\" (use .json, .bvh, .glb, .gltf or .pkl, or --from)");
}

bool is_curves_json(const std::string& text) {
  return text.substr(0, 4096).find(std::string("\"") + kCurvesFormat + "\"") != std::string::npos;
}

namespace {
// Our JSON and PhantomDance's JSON share the extension: ours names itself in "format".
bool looks_like_phantomdance(const std::string& text) {
  const auto head = text.substr(0, 4096);
  return head.find("\"danceformer.motion\"") == std::string::npos &&
         (text.find("\"bone_name\"") != std::string::npos || text.find("\"root_positions\"") != std::string::npos);
}
}  // namespace

motion::MotionClip read_motion(const std::filesystem::path& path, MotionFormat format) {
  if (format == MotionFormat::kAuto) format = format_from_path(path);
  switch (format) {
    case MotionFormat::kJson: {
      const std::string text = read_file_text(path, 1ull << 31);
      // generate's curves (io/curves_json.h): sampled at generate's default 60 fps.
      if (is_curves_json(text)) return curves::Curves(curves_from_json(text, path.string())).sample(kCurvesSampleFps);
      return looks_like_phantomdance(text) ? parse_phantomdance(text, path.string())
                                           : parse_json_motion(text, path.string());
    }
    case MotionFormat::kPhantomDance: return read_phantomdance(path);
    case MotionFormat::kBvh: return read_bvh(path);
    case MotionFormat::kGlb:
    case MotionFormat::kGltf: return read_gltf(path);
    case MotionFormat::kAist: return read_aist(path);
    case MotionFormat::kDwm: throw usage_error("dwm: not available yet");
    case MotionFormat::kAuto: break;
  }
  throw internal_error("read_motion: bad format");
}

void write_motion(const std::filesystem::path& path, const motion::MotionClip& clip_in,
                  const WriteOptions& options) {
  options.validate();
  const std::string ext = lower_extension(path);
  if (ext != "json" && ext != "bvh" && ext != "glb" && ext != "gltf" && ext != "fbx") {
    throw usage_error(path.string(), ": cannot tell the output format from the extension \".", ext,
                      "\" (use .glb, .gltf, .fbx, .bvh or .json)");
  }
  {
    const auto err = clip_in.validation_error();
    if (!err.empty()) throw internal_error(path.string(), ": refusing to write an invalid motion: ", err);
  }
  const motion::MotionClip resampled =
      options.fps > 0 && options.fps != clip_in.fps ? clip_in.resampled(options.fps) : motion::MotionClip{};
  const motion::MotionClip& clip = options.fps > 0 && options.fps != clip_in.fps ? resampled : clip_in;
  if (ext == "json") return write_json_motion(path, clip);
  if (ext == "bvh") return write_bvh(path, clip, BvhOptions{options.rig});
  if (ext == "fbx") {
    FbxOptions fbx;
    fbx.rig = options.rig;
    return write_fbx(path, clip, fbx);
  }
  write_gltf(path, motion::keyframes_from_clip(clip), GltfOptions{options.rig});
}

}  // namespace df::io

// danceformer convert IN OUT [--fps N] [--from FORMAT] [--rig RIG]: any motion reader to any writer; IN may be
// a Dance with Melody pair folder (--from dwm, or any folder), retargeted onto SMPL (data/dwm.h).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "base/error.h"
#include "base/log.h"
#include "command.h"
#include "data/dwm.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "base/file.h"
#include "curves/tcb.h"
#include "motion/skeleton.h"

namespace {

struct ConvertOptions {
  std::string input, output, from;
  std::string rig = "smpl";
  double fps = 0;
};

void run_convert(const ConvertOptions& o) {
  using df::io::MotionFormat;
  const df::motion::Rig rig = df::motion::rig_from_string(o.rig);
  const MotionFormat format =
      o.from.empty() ? df::io::format_from_path(o.input) : df::io::parse_motion_format(o.from);
  std::error_code ec;
  if (!std::filesystem::exists(o.input, ec)) throw df::input_error(o.input, ": no such file");
  if (format == MotionFormat::kDwm && !std::filesystem::is_directory(o.input, ec))
    throw df::input_error(o.input, ": --from dwm needs a Dance with Melody pair folder (skeletons.json, config.json)");
  if (std::filesystem::weakly_canonical(o.input, ec) == std::filesystem::weakly_canonical(o.output, ec)) {
    throw df::usage_error("the output ", o.output, " would overwrite the input");
  }
  df::io::WriteOptions w;
  w.fps = o.fps;
  w.rig = rig;
  // generate's curves JSON to glTF without --fps: the curves' CUBICSPLINE keys (exact; on a beat
  // pulse within 0.2 mm, curves::Curves::to_keyframes), as
  // `generate --no-cleanup` writes them; to anything else: sampled at --fps (default 60).
  const std::string out_ext = df::lower_extension(o.output);
  if (format == MotionFormat::kJson && o.fps == 0 && (out_ext == "glb" || out_ext == "gltf")) {
    std::string head(4096, '\0');
    {
      std::ifstream in(o.input, std::ios::binary);
      in.read(head.data(), static_cast<std::streamsize>(head.size()));
      head.resize(static_cast<std::size_t>(std::max<std::streamsize>(0, in.gcount())));
    }
    if (df::io::is_curves_json(head)) {
      const df::curves::Curves curves(df::io::read_curves_json(o.input));
      df::io::write_gltf(o.output, curves.to_keyframes(), df::io::GltfOptions{rig});
      df::log_info("wrote ", o.output, ": the curves of ", o.input, " (CUBICSPLINE keys)");
      return;
    }
  }
  // Dance with Melody: the pair folder read and retargeted onto SMPL by the data stage
  // (data/dwm.h: read_dwm_sequence + retarget_dwm, the floor at y = 0), 25 fps.
  const auto clip = format == MotionFormat::kDwm ? df::data::read_dwm_motion(o.input) : df::io::read_motion(o.input, format);
  df::io::write_motion(o.output, clip, w);
  df::log_info("wrote ", o.output, ": ", clip.num_frames(), " frames at ", clip.fps, " fps");
}

void setup_convert(CLI::App& app) {
  auto opts = std::make_shared<ConvertOptions>();
  auto* cmd = app.add_subcommand(
      "convert",
      "Convert a motion between formats: reads .json (ours, generate's curves, or PhantomDance), .bvh, .glb/.gltf, "
      ".pkl (AIST++), a Dance with Melody pair folder (--from dwm); writes .glb (default glTF), .gltf + .bin, .fbx (FBX 7.4 binary), .bvh, .json");
  cmd->add_option("IN", opts->input, "Input motion file")->required();
  cmd->add_option("OUT", opts->output, "Output file; the format comes from its extension")->required();
  cmd->add_option("--fps", opts->fps, "Resample to this frame rate (default: keep the input's; 60 for curves: generate's .json, the exact .glb)")
      ->check(CLI::Range(0.001, 1000.0));
  cmd->add_option("--from", opts->from,
                  "Input format: json, phantomdance, aist, bvh, glb, gltf, dwm (default: from the extension)");
  cmd->add_option("--rig", opts->rig,
                  "Joint names of the written .glb/.gltf/.fbx/.bvh skeleton: smpl (Pelvis, L_Hip, ...), mixamo "
                  "(mixamorig:Hips, ...), unreal (pelvis, thigh_l, ...) or unity (Hips, LeftUpperLeg, ...); "
                  "docs/FORMATS.md lists them. Inputs with any of these names are read")
      ->capture_default_str();
  cmd->callback([opts] { run_convert(*opts); });
}

}  // namespace

DANCEFORMER_COMMAND("convert", setup_convert);

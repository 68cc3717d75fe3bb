// Real clients: every exported .glb / .gltf passes the Khronos glTF validator with no error, and
// Blender (headless) imports the .glb and the .bvh with the joints where we put them (1 mm).
#include <gtest/gtest.h>

#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"
#include "motion/keyframes.h"

using namespace df;
using namespace df::motion;
using df::test::TempDir;

namespace {

std::filesystem::path validator_script() { return test::source_dir() / "tools/validator/validate.js"; }

#define REQUIRE_VALIDATOR()                                                                   \
  do {                                                                                        \
    if (!test::have_program("node")) GTEST_SKIP() << "needs node (Debian's nodejs)";           \
    if (!std::filesystem::exists(test::source_dir() / "tools/validator/node_modules/gltf-validator")) \
      GTEST_SKIP() << "needs gltf-validator: run scripts/setup.sh (npm ci in tools/validator)"; \
  } while (0)

void expect_valid(const std::filesystem::path& file) {
  const auto r = test::run_program({"node", validator_script().string(), file.string()});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("errors 0,"), std::string::npos) << r.out;
  std::printf("%s", r.out.c_str());
}

// Cubic keys at beat-like uneven times with non-zero tangents (what the curves stage writes).
Keyframes cubic_keyframes() {
  const auto clip = test::random_clip(120, 30, 21);
  Keyframes k;
  const std::vector<int> key_frames = {0, 13, 29, 41, 60, 77, 90, 119};
  auto setup = [&](auto& tr) {
    tr.interpolation = Interpolation::kCubicSpline;
    for (int f : key_frames) tr.times_s.push_back(f / 30.0);
  };
  setup(k.root_translation_m);
  for (size_t i = 0; i < key_frames.size(); ++i) {
    const int f = key_frames[i];
    const int f1 = std::min(f + 1, 119), f0 = std::max(f - 1, 0);
    const Vec3 d = (clip.frames[f1].root_translation_m - clip.frames[f0].root_translation_m) * (30.0 / (f1 - f0));
    k.root_translation_m.values.insert(k.root_translation_m.values.end(), {d, clip.frames[f].root_translation_m, d});
  }
  for (int j = 0; j < kNumJoints; ++j) {
    setup(k.rotations[j]);
    for (int f : key_frames) {
      const Quat q = clip.frames[f].local_rotations[j];
      const Quat d{0.1 * q.y, -0.1 * q.x, 0.05, -0.02};  // arbitrary finite tangents
      k.rotations[j].values.insert(k.rotations[j].values.end(), {d, q, d});
    }
  }
  return k;
}

}  // namespace

TEST(clients_test, khronos_validator_accepts_every_export) {
  REQUIRE_VALIDATOR();
  TempDir dir;
  const auto example = io::read_motion(test::source_dir() / "samples/example_motion.json");
  io::write_motion(dir / "example.glb", example);
  io::write_motion(dir / "example.gltf", example);
  io::write_motion(dir / "random60.glb", test::random_clip(300, 60, 5, 3.0));
  io::write_gltf(dir / "cubic.glb", cubic_keyframes());
  io::write_gltf(dir / "cubic.gltf", cubic_keyframes());
  Keyframes one = keyframes_from_clip(test::random_clip(1, 30, 2));  // a single frame
  io::write_gltf(dir / "single.glb", one);
  for (const char* f : {"example.glb", "example.gltf", "random60.glb", "cubic.glb", "cubic.gltf", "single.glb"}) {
    SCOPED_TRACE(f);
    expect_valid(dir / f);
  }
}

TEST(clients_test, validator_script_reports_errors) {
  // The check itself can fail: a .glb whose JSON chunk is broken is an error.
  REQUIRE_VALIDATOR();
  TempDir dir;
  io::write_motion(dir / "m.glb", test::random_clip(5, 30, 1));
  auto bytes = read_file_bytes(dir / "m.glb");
  bytes[24] = '#';  // inside the JSON chunk
  write_file_atomic(dir / "bad.glb", std::string(bytes.begin(), bytes.end()));
  const auto r = test::run_program({"node", validator_script().string(), (dir / "bad.glb").string()});
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
}

TEST(clients_test, blender_imports_glb_and_bvh_with_joints_within_1_mm) {
  if (!test::have_program("blender")) GTEST_SKIP() << "needs blender (Debian's package)";
  TempDir dir;
  for (const auto& [name, clip] : {std::pair{std::string("example"),
                                             io::read_motion(test::source_dir() / "samples/example_motion.json")},
                                   std::pair{std::string("random"), test::random_clip(90, 30, 8, 2.5)}}) {
    SCOPED_TRACE(name);
    io::write_motion(dir / (name + ".glb"), clip);
    io::write_motion(dir / (name + ".bvh"), clip);
    const std::vector<int> frames = {0, 1, 17, 45, clip.num_frames() - 1};
    write_file_atomic(dir / (name + ".expected.json"), test::expected_positions_json(clip, frames).dump());
    const auto r = test::run_blender(
        {"-b", "--factory-startup", "--python",
         (test::source_dir() / "tools/blender/check_import.py").string(), "--",
         "--expected", (dir / (name + ".expected.json")).string(),
         (dir / (name + ".glb")).string(), (dir / (name + ".bvh")).string()},
        300);
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    // Both files were checked and passed.
    size_t ok = 0;
    for (size_t p = r.out.find("blender-check"); p != std::string::npos; p = r.out.find("blender-check", p + 1)) {
      const auto line = r.out.substr(p, r.out.find('\n', p) - p);
      std::printf("%s\n", line.c_str());
      ok += line.find(": OK") != std::string::npos;
    }
    EXPECT_EQ(ok, 2u) << r.out;
  }
}

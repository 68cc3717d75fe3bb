// convert of a 3-minute 60 fps motion (10801 frames) to .glb and .fbx, and its parts.
//   build/bin/bench_io [--benchmark_filter=...]
// The input is a synthetic smooth motion written once to a temporary folder in each format.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "io/formats.h"
#include "io/motion_io.h"

namespace {

using namespace df;
namespace fs = std::filesystem;

constexpr double kFps = 60;
constexpr int kFrames = 3 * 60 * 60 + 1;

motion::MotionClip three_minutes() {
  std::mt19937 rng(1);
  std::normal_distribution<double> n;
  motion::MotionClip clip;
  clip.fps = kFps;
  std::array<motion::Vec3, motion::kNumJoints> axis;
  for (auto& a : axis) a = motion::normalized(motion::Vec3{n(rng), n(rng), n(rng)});
  clip.frames.resize(kFrames);
  for (int t = 0; t < kFrames; ++t) {
    const double s = t / kFps;
    clip.frames[t].root_translation_m = {std::sin(0.3 * s), 0.9 + 0.05 * std::sin(4 * s), 0.2 * std::cos(0.2 * s)};
    for (int j = 0; j < motion::kNumJoints; ++j) {
      clip.frames[t].local_rotations[j] = motion::from_axis_angle(axis[j], std::sin((1 + 0.1 * j) * s));
    }
  }
  return clip;
}

struct Files {
  fs::path dir;
  motion::MotionClip clip;
  Files() : dir(fs::temp_directory_path() / ("danceformer-bench-io-" + std::to_string(::getpid()))), clip(three_minutes()) {
    fs::create_directories(dir);
    for (const char* ext : {"json", "bvh", "glb"}) io::write_motion(dir / (std::string("in.") + ext), clip);
  }
  ~Files() { std::error_code ec; fs::remove_all(dir, ec); }
};

Files& files() {
  static Files f;
  return f;
}

void BM_convert_to_glb(benchmark::State& state, const char* ext) {
  auto& f = files();
  const auto in = f.dir / (std::string("in.") + ext);
  for (auto _ : state) {
    const auto clip = io::read_motion(in);
    io::write_motion(f.dir / "out.glb", clip);
  }
  state.counters["frames"] = kFrames;
}
BENCHMARK_CAPTURE(BM_convert_to_glb, from_json, "json")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_convert_to_glb, from_bvh, "bvh")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_convert_to_glb, from_glb, "glb")->Unit(benchmark::kMillisecond);

void BM_write_glb(benchmark::State& state) {
  auto& f = files();
  for (auto _ : state) io::write_motion(f.dir / "out.glb", f.clip);
}
BENCHMARK(BM_write_glb)->Unit(benchmark::kMillisecond);

void BM_write_fbx(benchmark::State& state) {
  auto& f = files();
  for (auto _ : state) io::write_motion(f.dir / "out.fbx", f.clip);
}
BENCHMARK(BM_write_fbx)->Unit(benchmark::kMillisecond);

void BM_convert_glb_to_fbx(benchmark::State& state) {
  auto& f = files();
  for (auto _ : state) io::write_motion(f.dir / "out.fbx", io::read_motion(f.dir / "in.glb"));
}
BENCHMARK(BM_convert_glb_to_fbx)->Unit(benchmark::kMillisecond);

void BM_read_json(benchmark::State& state) {
  auto& f = files();
  for (auto _ : state) benchmark::DoNotOptimize(io::read_motion(f.dir / "in.json"));
}
BENCHMARK(BM_read_json)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

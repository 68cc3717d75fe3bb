// Curve fitting speed (docs/CURVES.md): 3 minutes of 25 fps motion, beats at 120 BPM, fitted on
// 1 and 2 threads; also curve sampling per joint-frame. Unit of work: one whole fit.
//   build-curves/bin/bench_curves --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "curves/fit.h"
#include "curves/tcb.h"

namespace {

// A smooth, dance-like synthetic motion: three sinusoids (0.1-1.1 Hz) per channel.
df::motion::MotionClip synthetic_motion(double fps, double seconds, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  df::motion::MotionClip clip;
  clip.fps = fps;
  const int n = static_cast<int>(seconds * fps) + 1;
  struct Wave {
    double amp, freq, phase;
  };
  std::vector<std::array<Wave, 3>> waves(3 + 3 * df::motion::kNumJoints);
  for (auto& w : waves)
    for (auto& x : w) x = {U(rng), 0.1 + 1.0 * U(rng), 6.283 * U(rng)};
  auto channel = [&](int i, double t) {
    double v = 0;
    for (const auto& w : waves[i]) v += w.amp * std::sin(6.283 * w.freq * t + w.phase);
    return v;
  };
  for (int f = 0; f < n; ++f) {
    const double t = f / fps;
    df::motion::Pose p;
    p.root_translation_m = {0.3 * channel(0, t), 0.9 + 0.05 * channel(1, t), 0.3 * channel(2, t)};
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      p.local_rotations[j] = df::motion::from_axis_angle(df::motion::Vec3{
          0.3 * channel(3 + 3 * j, t), 0.3 * channel(4 + 3 * j, t), 0.3 * channel(5 + 3 * j, t)});
    }
    clip.frames.push_back(p);
  }
  return clip;
}

const df::motion::MotionClip& three_minutes() {
  static const df::motion::MotionClip clip = synthetic_motion(25, 180, 1);
  return clip;
}

std::vector<double> beats_120bpm() {
  std::vector<double> b;
  for (double t = 0.25; t <= 179.9; t += 0.5) b.push_back(t);
  return b;
}

void BM_FitThreeMinutes(benchmark::State& state) {
  const auto& clip = three_minutes();
  const auto beats = beats_120bpm();
  df::curves::FitOptions opt;
  opt.num_threads = static_cast<int>(state.range(0));
  opt.fit_tcb = state.range(1) != 0;
  df::curves::FitStats stats;
  for (auto _ : state) {
    auto raw = df::curves::fit_curves(clip, beats, opt, &stats);
    benchmark::DoNotOptimize(raw);
  }
  const auto err = df::curves::curves_error(clip, df::curves::Curves(
                                                      df::curves::fit_curves(clip, beats, opt)));
  state.counters["fit_s"] = stats.time_s;
  state.counters["cpu_s"] = stats.cpu_s;
  state.counters["mean_iters"] = stats.mean_iterations;
  state.counters["max_iters"] = stats.max_iterations;
  state.counters["fk_mean_mm"] = err.fk_mean_mm;
  state.counters["beats"] = static_cast<double>(beats.size());
  state.counters["frames"] = clip.num_frames();
}
BENCHMARK(BM_FitThreeMinutes)
    ->Args({1, 1})
    ->Args({2, 1})
    ->Args({2, 0})
    ->ArgNames({"threads", "tcb"})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

void BM_SampleCurves(benchmark::State& state) {
  const auto& clip = three_minutes();
  static const df::curves::Curves curves(df::curves::fit_curves(clip, beats_120bpm()));
  for (auto _ : state) {
    auto c = curves.sample(60.0);
    benchmark::DoNotOptimize(c);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(180 * 60 + 1) *
                          df::motion::kNumJoints);
}
BENCHMARK(BM_SampleCurves)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

// Audio front end speed: decode + resample + beats + features of a song, as a multiple of real
// time on one core. The song is $DANCEFORMER_BENCH_AUDIO (scripts/bench_audio.sh makes a
// 3-minute MP3 from a Frets-on-Fire song); without it, a synthetic 3-minute WAV is written to a
// temporary file first.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "audio/audio.h"
#include "audio/beats.h"
#include "audio/features.h"

namespace {

std::filesystem::path synthetic_song() {
  // 180 s, 44.1 kHz stereo 16-bit: a 128 BPM kick + hat pattern over a chord.
  static std::filesystem::path p;
  if (!p.empty()) return p;
  p = std::filesystem::temp_directory_path() / "danceformer_bench_song.wav";
  const int sr = 44100, n = sr * 180;
  std::vector<int16_t> pcm(2 * static_cast<std::size_t>(n));
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 1);
  const double beat = 60.0 / 128;
  for (int i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / sr;
    const double ph = std::fmod(t, beat);
    double v = 0.2 * std::sin(2 * std::numbers::pi * 220 * t) + 0.1 * std::sin(2 * std::numbers::pi * 277.2 * t);
    v += 0.8 * std::exp(-ph * 30) * std::sin(2 * std::numbers::pi * 60 * ph);
    const double ph2 = std::fmod(t + beat / 2, beat);
    v += 0.2 * std::exp(-ph2 * 200) * noise(rng);
    const auto s = static_cast<int16_t>(std::clamp(v, -1.0, 1.0) * 20000);
    pcm[2 * i] = pcm[2 * i + 1] = s;
  }
  std::ofstream f(p, std::ios::binary);
  auto u32 = [&](uint32_t x) { f.write(reinterpret_cast<const char*>(&x), 4); };
  auto u16 = [&](uint16_t x) { f.write(reinterpret_cast<const char*>(&x), 2); };
  const uint32_t bytes = static_cast<uint32_t>(pcm.size() * 2);
  f.write("RIFF", 4); u32(36 + bytes); f.write("WAVEfmt ", 8); u32(16); u16(1); u16(2); u32(sr);
  u32(sr * 4); u16(4); u16(16); f.write("data", 4); u32(bytes);
  f.write(reinterpret_cast<const char*>(pcm.data()), bytes);
  return p;
}

std::filesystem::path song() {
  if (const char* e = std::getenv("DANCEFORMER_BENCH_AUDIO"); e && *e) return e;
  return synthetic_song();
}

void set_counters(benchmark::State& state, double audio_s) {
  state.counters["audio_s"] = audio_s;
  // real-time factor: seconds of audio per second of processing
  state.counters["x_realtime"] = benchmark::Counter(audio_s * static_cast<double>(state.iterations()),
                                                    benchmark::Counter::kIsRate);
}

void BM_DecodeResample(benchmark::State& state) {
  const auto p = song();
  double d = 0;
  for (auto _ : state) {
    df::audio::Audio a = df::audio::load_audio(p);
    d = a.duration_s;
    benchmark::DoNotOptimize(a.samples.data());
  }
  set_counters(state, d);
}

void BM_Beats(benchmark::State& state) {
  const df::audio::Audio a = df::audio::load_audio(song());
  for (auto _ : state) {
    auto r = df::audio::track_beats(a);
    benchmark::DoNotOptimize(r.beat_times_s.data());
  }
  set_counters(state, a.duration_s);
}

void BM_Features(benchmark::State& state) {
  const df::audio::Audio a = df::audio::load_audio(song());
  const auto beats = df::audio::track_beats(a).beat_times_s;
  for (auto _ : state) {
    auto f = df::audio::extract_features(a, beats);
    benchmark::DoNotOptimize(f.per_beat.data());
  }
  set_counters(state, a.duration_s);
}

// What `danceformer features SONG` does: decode + resample, one shared STFT analysis (onset
// envelope + framewise features), tempo, DP beats, per-beat and per-segment vectors.
void BM_DecodeBeatsFeatures(benchmark::State& state) {
  const auto p = song();
  double d = 0;
  for (auto _ : state) {
    const df::audio::Audio a = df::audio::load_audio(p);
    const df::audio::AnalysisResult r = df::audio::analyze_music(a);
    d = a.duration_s;
    benchmark::DoNotOptimize(r.features.per_beat.data());
  }
  set_counters(state, d);
}

}  // namespace

BENCHMARK(BM_DecodeResample)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Beats)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Features)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_DecodeBeatsFeatures)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_MAIN();

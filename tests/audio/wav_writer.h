// Test helper: writes small PCM WAV files (16-bit) and synthetic signals, so the audio tests
// make their fixtures at run time (no audio is committed).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <vector>

namespace df::test {

// interleaved samples in [-1, 1]
inline void write_wav16(const std::filesystem::path& p, const std::vector<float>& interleaved, int sr, int channels) {
  std::ofstream f(p, std::ios::binary);
  auto u32 = [&](uint32_t x) { f.write(reinterpret_cast<const char*>(&x), 4); };
  auto u16 = [&](uint16_t x) { f.write(reinterpret_cast<const char*>(&x), 2); };
  const uint32_t bytes = static_cast<uint32_t>(interleaved.size() * 2);
  f.write("RIFF", 4);
  u32(36 + bytes);
  f.write("WAVEfmt ", 8);
  u32(16);
  u16(1);
  u16(static_cast<uint16_t>(channels));
  u32(static_cast<uint32_t>(sr));
  u32(static_cast<uint32_t>(sr * channels * 2));
  u16(static_cast<uint16_t>(channels * 2));
  u16(16);
  f.write("data", 4);
  u32(bytes);
  std::vector<int16_t> pcm(interleaved.size());
  for (std::size_t i = 0; i < pcm.size(); ++i) {
    pcm[i] = static_cast<int16_t>(std::lround(std::clamp(interleaved[i], -1.0f, 1.0f) * 32767.0f));
  }
  f.write(reinterpret_cast<const char*>(pcm.data()), static_cast<std::streamsize>(pcm.size() * 2));
}

// Decaying noise bursts (drum-like clicks) at the given times over a quiet 220 Hz tone.
inline std::vector<float> click_track(double duration_s, int sr, const std::vector<double>& clicks_s,
                                      double tone_amp = 0.02) {
  std::vector<float> y(static_cast<std::size_t>(duration_s * sr));
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = static_cast<float>(tone_amp * std::sin(2 * std::numbers::pi * 220.0 * i / sr));
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 1);
  const int len = sr / 50;
  for (double c : clicks_s) {
    const auto start = static_cast<std::size_t>(c * sr);
    for (int k = 0; k < len && start + k < y.size(); ++k) y[start + k] += static_cast<float>(0.5 * n(rng) * std::exp(-k / (sr * 0.003)));
  }
  return y;
}

inline std::vector<double> grid(double first_s, double period_s, double until_s) {
  std::vector<double> g;
  for (double t = first_s; t < until_s; t += period_s) g.push_back(t);
  return g;
}

// mono -> interleaved with `channels` copies
inline std::vector<float> interleave(const std::vector<float>& mono, int channels) {
  std::vector<float> out(mono.size() * channels);
  for (std::size_t i = 0; i < mono.size(); ++i) for (int c = 0; c < channels; ++c) out[i * channels + c] = mono[i];
  return out;
}

}  // namespace df::test

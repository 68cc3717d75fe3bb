// FFT, STFT framing, mel / chroma details, delta and power_to_db against direct formulas.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "audio/chroma.h"
#include "base/error.h"
#include "audio/features.h"
#include "base/fft.h"
#include "audio/mel.h"
#include "audio/onset.h"
#include "audio/stft.h"

namespace df::audio {
namespace {

template <typename T>
void check_fft(std::size_t n, double tol) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<T> x(n), re(n / 2 + 1), im(n / 2 + 1), back(n);
  for (auto& v : x) v = static_cast<T>(u(rng));
  RealFft<T> fft(n);
  fft.forward(x.data(), re.data(), im.data());
  for (std::size_t k = 0; k <= n / 2; ++k) {
    std::complex<double> acc = 0;
    for (std::size_t j = 0; j < n; ++j) acc += static_cast<double>(x[j]) * std::polar(1.0, -2.0 * std::numbers::pi * j * k / n);
    ASSERT_NEAR(re[k], acc.real(), tol) << n << " bin " << k;
    ASSERT_NEAR(im[k], acc.imag(), tol) << n << " bin " << k;
  }
  fft.inverse(re.data(), im.data(), back.data());
  for (std::size_t j = 0; j < n; ++j) ASSERT_NEAR(back[j] / n, x[j], tol) << n << " sample " << j;
}

TEST(Fft, MatchesTheDirectDftAndInverts) {
  for (std::size_t n : {4u, 8u, 16u, 64u, 256u, 1024u}) check_fft<double>(n, 1e-9);
  for (std::size_t n : {8u, 128u, 2048u}) check_fft<float>(n, 2e-3);
  EXPECT_ANY_THROW(RealFft<float>(100));
}

TEST(Stft, FrameCountsAndCentring) {
  EXPECT_EQ(stft_frame_count(22050, 2048, 512, true), 44u);  // 1 + floor(22050 / 512)
  EXPECT_EQ(stft_frame_count(1, 2048, 512, true), 1u);
  EXPECT_EQ(stft_frame_count(2047, 2048, 512, false), 0u);
  EXPECT_EQ(stft_frame_count(2048 + 512, 2048, 512, false), 2u);
  // An impulse at sample 5120 = frame 10's centre: frame 10 sees it at the window peak (1.0),
  // so |X| = 1 in every bin.
  std::vector<float> x(20000, 0.0f);
  x[5120] = 1.0f;
  const ComplexSpectrogram s = stft(x, 2048, 512, true);
  EXPECT_EQ(s.frames, 1 + 20000 / 512);
  for (int k = 0; k < s.bins; k += 97) EXPECT_NEAR(std::hypot(s.re[k * s.frames + 10], s.im[k * s.frames + 10]), 1.0, 1e-6);
  // periodic Hann
  const auto w = hann_window(8, true);
  EXPECT_FLOAT_EQ(w[0], 0.0f);
  EXPECT_FLOAT_EQ(w[4], 1.0f);
  EXPECT_NEAR(w[2], 0.5f, 1e-7);
}

TEST(Mel, SlaneyScaleAnchorsAndArea) {
  EXPECT_NEAR(hz_to_mel(1000.0), 15.0, 1e-12);
  EXPECT_NEAR(hz_to_mel(200.0 / 3.0), 1.0, 1e-12);
  EXPECT_NEAR(mel_to_hz(hz_to_mel(5000.0)), 5000.0, 1e-9);
  EXPECT_NEAR(hz_to_mel(700.0, true), 2595.0 * std::log10(2.0), 1e-9);
  const Filterbank fb = mel_filterbank(22050, 2048, 40);
  ASSERT_EQ(fb.rows, 40);
  ASSERT_EQ(fb.cols, 1025);
  // Slaney norm: each triangle has area ~1 in Hz (weight * bin width summed).
  for (int r = 5; r < 40; r += 7) {
    double area = 0;
    for (int c = 0; c < fb.cols; ++c) area += fb.at(r, c) * 22050.0 / 2048;
    EXPECT_NEAR(area, 1.0, 0.05) << r;
  }
  std::vector<float> db = {1.0f, 1e-12f, 100.0f};
  power_to_db_inplace(db.data(), db.size());
  EXPECT_FLOAT_EQ(db[0], 0.0f);
  EXPECT_FLOAT_EQ(db[1], -100.0f);
  EXPECT_FLOAT_EQ(db[2], 20.0f);
  clamp_top_db(db.data(), db.size(), 80.0);
  EXPECT_FLOAT_EQ(db[1], -60.0f);
}

TEST(Mel, ABlockOfSpectraGivesApplysValuesBitForBit) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 3.0f);
  for (const Filterbank& fb : {mel_filterbank(22050, 2048, 128), chroma_filterbank(22050, 2048)}) {
    for (int n = 1; n <= Filterbank::kBlock; ++n) {
      const std::size_t stride = static_cast<std::size_t>(fb.cols) + 3;  // rows need not be packed
      std::vector<float> in(stride * n);
      for (auto& v : in) v = u(rng);
      Filterbank::SpectraBlock b;
      b.fill(in.data(), n, fb.cols, stride);
      std::vector<float> out(static_cast<std::size_t>(fb.rows) * n, -1.0f), one(static_cast<std::size_t>(fb.rows));
      fb.apply_block(b, out.data());
      for (int k = 0; k < n; ++k) {
        fb.apply(in.data() + k * stride, one.data());
        for (int r = 0; r < fb.rows; ++r) ASSERT_EQ(out[k * fb.rows + r], one[r]) << fb.rows << " rows, " << n << " spectra, k " << k;
      }
    }
  }
  Filterbank::SpectraBlock b;
  std::vector<float> in(10);
  EXPECT_THROW(b.fill(in.data(), 0, 10, 10), df::Error);
  EXPECT_THROW(b.fill(in.data(), Filterbank::kBlock + 1, 10, 10), df::Error);
}

TEST(Chroma, PitchTuningOfKnownFrequencies) {
  // 25 cents sharp of A440 -> tuning 0.25 (the histogram's left edge, resolution 0.01)
  std::vector<double> f(50, 440.0 * std::pow(2.0, 0.25 / 12.0));
  EXPECT_NEAR(pitch_tuning(f), 0.25, 0.0100001);
  std::vector<double> flat(50, 440.0 * std::pow(2.0, -0.3 / 12.0));
  EXPECT_NEAR(pitch_tuning(flat), -0.3, 0.0100001);
  EXPECT_EQ(pitch_tuning({}), 0.0);
  // chroma filterbank with base_c: A (440 Hz) lands on index 9
  const Filterbank fb = chroma_filterbank(22050, 2048);
  const int bin = static_cast<int>(std::lround(440.0 * 2048 / 22050));
  int best = 0;
  for (int c = 1; c < 12; ++c) if (fb.at(c, bin) > fb.at(best, bin)) best = c;
  EXPECT_EQ(best, 9);
}

TEST(Delta, SavitzkyGolayTapsAndInterpEdges) {
  // A quadratic x = t^2: first derivative 2t (exact for the order-1 LS slope on symmetric
  // windows), second derivative 2 everywhere (interp edges included).
  const std::size_t n = 20;
  std::vector<float> x(n), d1(n), d2(n);
  for (std::size_t t = 0; t < n; ++t) x[t] = static_cast<float>(t * t);
  savgol_delta(x.data(), n, 1, 1, d1.data());
  savgol_delta(x.data(), n, 1, 2, d2.data());
  for (std::size_t t = 4; t + 4 < n; ++t) EXPECT_NEAR(d1[t], 2.0 * t, 1e-4) << t;
  for (std::size_t t = 0; t < 4; ++t) {
    EXPECT_NEAR(d1[t], d1[4], 1e-6);          // LS line over the first 9 samples: constant slope
    EXPECT_NEAR(d1[n - 1 - t], d1[n - 5], 1e-6);
  }
  for (std::size_t t = 0; t < n; ++t) EXPECT_NEAR(d2[t], 2.0, 1e-4) << t;
  // Too short for width 9: zeros.
  std::vector<float> s(5, 1.0f), ds(5, 9.0f);
  savgol_delta(s.data(), 5, 1, 1, ds.data());
  for (float v : ds) EXPECT_EQ(v, 0.0f);
}

TEST(Onset, FluxMedianAndPadding) {
  // 3 frames x 4 bands: frame 1 rises by 1, 2, 3, 4 dB, frame 2 falls.
  const std::vector<float> s = {0, 0, 0, 0, 1, 2, 3, 4, 0, 0, 0, 0};
  OnsetOptions o;
  o.aggregate = Aggregate::kMedian;
  const auto env = onset_strength_from_db(s.data(), 3, 4, o);
  ASSERT_EQ(env.size(), 3u);  // centred: padded by 1 + 2048 / 1024 = 3 and truncated
  EXPECT_EQ(env[0], 0.0f);
  EXPECT_EQ(env[2], 0.0f);
  o.center = false;
  const auto env2 = onset_strength_from_db(s.data(), 3, 4, o);
  ASSERT_EQ(env2.size(), 3u);
  EXPECT_FLOAT_EQ(env2[1], 2.5f);  // median of 1, 2, 3, 4
  EXPECT_FLOAT_EQ(env2[2], 0.0f);
  o.aggregate = Aggregate::kMean;
  EXPECT_FLOAT_EQ(onset_strength_from_db(s.data(), 3, 4, o)[1], 2.5f);
  EXPECT_EQ(time_to_frames(8.0, 22050, 512), 344);
  EXPECT_EQ(time_to_frames(8.0, 8000, 32), 2000);
}

}  // namespace
}  // namespace df::audio

#include "audio/stft.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "base/error.h"

namespace df::audio {

std::vector<float> hann_window(int n, bool periodic) {
  // ref: scipy.signal.windows.hann: w[j] = 0.5 - 0.5 cos(2 pi j / M), M = n (periodic) or n - 1.
  std::vector<float> w(static_cast<std::size_t>(std::max(n, 0)));
  const double m = periodic ? n : n - 1;
  for (int j = 0; j < n; ++j) {
    w[j] = m > 0 ? static_cast<float>(0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * j / m)) : 1.0f;
  }
  return w;
}

std::size_t stft_frame_count(std::size_t n_samples, int n_fft, int hop, bool center) {
  if (center) return 1 + n_samples / static_cast<std::size_t>(hop);
  if (n_samples < static_cast<std::size_t>(n_fft)) return 0;
  return 1 + (n_samples - n_fft) / static_cast<std::size_t>(hop);
}

Stft::Stft(int n_fft, int hop, bool center, std::vector<float> window)
    : n_fft_(n_fft), hop_(hop), center_(center), window_(std::move(window)), fft_(n_fft) {
  if (hop <= 0) throw internal_error("Stft: hop must be positive");
  if (window_.empty()) window_ = hann_window(n_fft, true);
  if (static_cast<int>(window_.size()) != n_fft) throw internal_error("Stft: window size != n_fft");
  frame_.resize(n_fft);
  re_.resize(bins());
  im_.resize(bins());
}

const float* Stft::windowed_frame(const float* x, std::size_t n, std::size_t t) {
  // ref: librosa 0.10 stft: centred frame t covers x[t*hop - n_fft/2, t*hop + n_fft/2) (zeros
  // outside, pad_mode="constant"); not centred: x[t*hop, t*hop + n_fft).
  const long long start = static_cast<long long>(t) * hop_ - (center_ ? n_fft_ / 2 : 0);
  const long long end = start + n_fft_;
  if (start >= 0 && end <= static_cast<long long>(n)) {
    const float* src = x + start;
    for (int j = 0; j < n_fft_; ++j) frame_[j] = src[j] * window_[j];
  } else {
    for (int j = 0; j < n_fft_; ++j) {
      const long long i = start + j;
      frame_[j] = (i >= 0 && i < static_cast<long long>(n)) ? x[i] * window_[j] : 0.0f;
    }
  }
  return frame_.data();
}

void Stft::spectrum(const float* x, std::size_t n, std::size_t t, float* re, float* im) {
  fft_.forward(windowed_frame(x, n, t), re, im);
}

void Stft::power(const float* x, std::size_t n, std::size_t t, float* power) {
  fft_.forward(windowed_frame(x, n, t), re_.data(), im_.data());
  const int b = bins();
  for (int k = 0; k < b; ++k) power[k] = re_[k] * re_[k] + im_[k] * im_[k];
}

ComplexSpectrogram stft(const std::vector<float>& x, int n_fft, int hop, bool center,
                        std::vector<float> window) {
  Stft s(n_fft, hop, center, std::move(window));
  ComplexSpectrogram out;
  out.bins = s.bins();
  out.frames = s.frames(x.size());
  out.re.resize(out.bins * out.frames);
  out.im.resize(out.bins * out.frames);
  std::vector<float> re(out.bins), im(out.bins);
  for (std::size_t t = 0; t < out.frames; ++t) {
    s.spectrum(x.data(), x.size(), t, re.data(), im.data());
    for (int k = 0; k < out.bins; ++k) {
      out.re[k * out.frames + t] = re[k];
      out.im[k * out.frames + t] = im[k];
    }
  }
  return out;
}

}  // namespace df::audio

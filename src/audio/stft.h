// Short-time Fourier transform with librosa >= 0.9 conventions (../shared/docs/SPECS.md §1.3): periodic Hann
// window, centred frames with zero padding, one-sided spectrum without scaling.
#pragma once

#include <cstddef>
#include <vector>

#include "base/fft.h"

namespace df::audio {

inline constexpr int kNfft = 2048;
inline constexpr int kHop = 512;

// ref: scipy.signal.get_window('hann', n, fftbins=True) (periodic) / fftbins=False (symmetric).
std::vector<float> hann_window(int n, bool periodic = true);

// ref: librosa 0.10 core/spectrum.py stft: 1 + floor(L / hop) frames when centred; else
// 1 + floor((L - n_fft) / hop) (0 when L < n_fft).
std::size_t stft_frame_count(std::size_t n_samples, int n_fft, int hop, bool center);

// Frames and transforms a signal one frame at a time, with no allocation per frame.
class Stft {
 public:
  // n_fft: a power of two; window: n_fft values (empty = periodic Hann).
  Stft(int n_fft, int hop, bool center = true, std::vector<float> window = {});
  int n_fft() const { return n_fft_; }
  int bins() const { return n_fft_ / 2 + 1; }
  int hop() const { return hop_; }
  std::size_t frames(std::size_t n_samples) const { return stft_frame_count(n_samples, n_fft_, hop_, center_); }
  // The windowed frame t of x (zero outside the signal), into an internal buffer.
  const float* windowed_frame(const float* x, std::size_t n, std::size_t t);
  // Spectrum of frame t: re/im hold bins() values each.
  void spectrum(const float* x, std::size_t n, std::size_t t, float* re, float* im);
  // |X|^2 of frame t: power holds bins() values.
  void power(const float* x, std::size_t n, std::size_t t, float* power);

 private:
  int n_fft_, hop_;
  bool center_;
  std::vector<float> window_, frame_, re_, im_;
  RealFft<float> fft_;
};

// The complex STFT as a bins x frames matrix (row-major), for tests and tools.
struct ComplexSpectrogram {
  int bins = 0;
  std::size_t frames = 0;
  std::vector<float> re, im;  // re[bin * frames + t]
};
ComplexSpectrogram stft(const std::vector<float>& x, int n_fft, int hop, bool center,
                        std::vector<float> window = {});

}  // namespace df::audio

// A small real FFT for power-of-two sizes (radix-2, split real/imaginary arrays so the compiler
// vectorises the butterflies). Used by the STFT (n_fft 2048, float) and the tempogram
// autocorrelation (double). Plans are built once and reused: no allocation per transform.
#pragma once

#include <cstddef>
#include <vector>

namespace df::audio {

template <typename T>
class RealFft {
 public:
  // n must be a power of two >= 4; throws df::internal_error otherwise.
  explicit RealFft(std::size_t n);
  std::size_t size() const { return n_; }
  // Forward transform without scaling (numpy.fft.rfft convention):
  // X[k] = sum_j x[j] exp(-2 pi i j k / n), k = 0..n/2. `in` has n values; re/im have n/2 + 1.
  void forward(const T* in, T* re, T* im);
  // Inverse of forward without the 1/n factor: x[j] = sum_k X[k] exp(+2 pi i j k / n) over the
  // full Hermitian spectrum (numpy.fft.irfft(X) * n). re/im have n/2 + 1 values; `out` has n.
  void inverse(const T* re, const T* im, T* out);

 private:
  void complex_fft(T* re, T* im, bool inverse) const;
  std::size_t n_ = 0, m_ = 0;          // real size, complex size (n / 2)
  std::vector<std::size_t> bitrev_;    // m entries
  std::vector<T> tw_re_, tw_im_;       // per-stage twiddles, stage h at [h, 2h)
  std::vector<T> post_re_, post_im_;   // exp(-2 pi i k / n), k < m
  std::vector<T> zr_, zi_;             // scratch (m)
};

extern template class RealFft<float>;
extern template class RealFft<double>;

}  // namespace df::audio

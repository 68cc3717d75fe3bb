// The project's one FFT (the STFT and tempogram of src/audio, NPSS of src/eval):
//   ComplexFft<T>  radix-2 complex FFT of a power-of-two size, split real / imaginary arrays (the
//                  compiler vectorises the butterflies); plans built once, no allocation per run;
//   RealFft<T>     a real FFT of a power-of-two size through one ComplexFft of half the size
//                  (the STFT, n_fft 2048 float; the tempogram autocorrelation, double);
//   Dft            the DFT of any length (double): radix-2 for powers of two, Bluestein's
//                  chirp-z otherwise (numpy.fft.fft, unnormalised forward).
// ref: Cooley & Tukey 1965; Bluestein 1970 ("A linear filtering approach to the computation of
// the discrete Fourier transform").
#pragma once

#include <complex>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace df {

template <typename T>
class ComplexFft {
 public:
  // m must be a power of two >= 1; throws df::internal_error otherwise.
  explicit ComplexFft(std::size_t m);
  std::size_t size() const { return m_; }
  // In place, unnormalised: forward exp(-2 pi i j k / m), inverse exp(+...). re and im are two
  // arrays that do not overlap (the butterflies are vectorised on that assumption).
  void run(T* re, T* im, bool inverse) const;

 private:
  std::size_t m_ = 0;
  std::vector<std::uint32_t> swaps_;   // the bit-reversal permutation as pairs (i, r), i < r
  std::vector<T> tw_re_, tw_im_;       // per-stage twiddles, stage h at [h, 2h)
};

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
  std::size_t n_ = 0, m_ = 0;          // real size, complex size (n / 2)
  ComplexFft<T> fft_;
  std::vector<T> post_re_, post_im_;   // exp(-2 pi i k / n), k < m
  std::vector<T> zr_, zi_;             // scratch (m)
};

extern template class ComplexFft<float>;
extern template class ComplexFft<double>;
extern template class RealFft<float>;
extern template class RealFft<double>;

// The unnormalised forward DFT of sequences of one length n >= 1 (numpy.fft.fft).
class Dft {
 public:
  explicit Dft(std::size_t n);
  std::size_t size() const { return n_; }
  std::vector<std::complex<double>> complex_dft(const std::vector<std::complex<double>>& x) const;
  // The DFTs of two real sequences with one complex transform: z = x + i y, then
  // X_k = (Z_k + conj(Z_{n-k})) / 2, Y_k = (Z_k - conj(Z_{n-k})) / (2i).
  void real_pair(const std::vector<double>& x, const std::vector<double>& y, std::vector<std::complex<double>>& fx,
                 std::vector<std::complex<double>>& fy) const;

 private:
  std::size_t n_;
  bool pow2_;
  ComplexFft<double> plan_;
  std::vector<double> w_re_, w_im_, fb_re_, fb_im_;  // Bluestein's chirp and its transform
};

}  // namespace df

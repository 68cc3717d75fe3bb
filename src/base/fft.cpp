#include "base/fft.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "base/error.h"

namespace df {

namespace {
std::size_t checked_real_size(std::size_t n) {
  if (n < 4 || (n & (n - 1)) != 0) throw internal_error("RealFft: size ", n, " is not a power of two >= 4");
  return n;
}
}  // namespace

template <typename T>
ComplexFft<T>::ComplexFft(std::size_t m) : m_(m) {
  if (m < 1 || (m & (m - 1)) != 0) throw internal_error("ComplexFft: size ", m, " is not a power of two");
  if (m_ > (std::size_t{1} << 31)) throw internal_error("ComplexFft: size ", m, " is too large");
  int bits = 0;
  while ((std::size_t{1} << bits) < m_) ++bits;
  // Only the pairs that move, in increasing i: the permutation without a branch per element.
  for (std::size_t i = 0; i < m_; ++i) {
    std::size_t r = 0;
    for (int b = 0; b < bits; ++b) r |= ((i >> b) & 1u) << (bits - 1 - b);
    if (r > i) {
      swaps_.push_back(static_cast<std::uint32_t>(i));
      swaps_.push_back(static_cast<std::uint32_t>(r));
    }
  }
  tw_re_.assign(std::max<std::size_t>(m_, 2), 0);
  tw_im_.assign(std::max<std::size_t>(m_, 2), 0);
  for (std::size_t h = 1; h < m_; h <<= 1) {
    for (std::size_t j = 0; j < h; ++j) {
      const double a = -std::numbers::pi * static_cast<double>(j) / static_cast<double>(h);
      tw_re_[h + j] = static_cast<T>(std::cos(a));
      tw_im_[h + j] = static_cast<T>(std::sin(a));
    }
  }
}

template <typename T>
RealFft<T>::RealFft(std::size_t n) : n_(checked_real_size(n)), m_(n / 2), fft_(n / 2) {
  post_re_.resize(m_);
  post_im_.resize(m_);
  for (std::size_t k = 0; k < m_; ++k) {
    const double a = -2.0 * std::numbers::pi * static_cast<double>(k) / static_cast<double>(n_);
    post_re_[k] = static_cast<T>(std::cos(a));
    post_im_[k] = static_cast<T>(std::sin(a));
  }
  zr_.resize(m_);
  zi_.resize(m_);
}

// A loop whose iterations touch disjoint elements (re and im are two arrays; a butterfly's two
// halves do not overlap): vectorised without the run-time aliasing checks that, once per group,
// cost more than the group's butterflies (2.7x on a 1024-point float transform).
#if defined(__clang__)
#define DF_INDEPENDENT_ITERATIONS _Pragma("clang loop vectorize(assume_safety)")
#elif defined(__GNUC__)
#define DF_INDEPENDENT_ITERATIONS _Pragma("GCC ivdep")
#else
#define DF_INDEPENDENT_ITERATIONS
#endif

namespace {
// One radix-2 butterfly with twiddle (w_r, w_i): b' = a - w b, a' = a + w b.
template <typename T>
inline void butterfly(T& ar, T& ai, T& br, T& bi, T w_r, T w_i) {
  const T tr = w_r * br - w_i * bi;
  const T ti = w_r * bi + w_i * br;
  br = ar - tr;
  bi = ai - ti;
  ar += tr;
  ai += ti;
}
}  // namespace

template <typename T>
void ComplexFft<T>::run(T* re, T* im, bool inverse) const {
  // ref: iterative radix-2 decimation-in-time Cooley-Tukey (bit-reversed input order).
  for (std::size_t k = 0; k < swaps_.size(); k += 2) {
    const std::size_t i = swaps_[k], r = swaps_[k + 1];
    std::swap(re[i], re[r]);
    std::swap(im[i], im[r]);
  }
  const T sign = inverse ? T(-1) : T(1);
  // The first two stages (h = 1, 2) have one or two butterflies per group: their own loops over
  // the groups, so that they are not a loop of one or two iterations each (the same arithmetic,
  // in the same order, as the general stage below).
  std::size_t h = 1;
  if (m_ >= 2) {
    const T w_r = tw_re_[1], w_i = sign * tw_im_[1];
    for (std::size_t b = 0; b < m_; b += 2) butterfly(re[b], im[b], re[b + 1], im[b + 1], w_r, w_i);
    h = 2;
  }
  if (m_ >= 4) {
    const T w0r = tw_re_[2], w0i = sign * tw_im_[2], w1r = tw_re_[3], w1i = sign * tw_im_[3];
    for (std::size_t b = 0; b < m_; b += 4) {
      butterfly(re[b], im[b], re[b + 2], im[b + 2], w0r, w0i);
      butterfly(re[b + 1], im[b + 1], re[b + 3], im[b + 3], w1r, w1i);
    }
    h = 4;
  }
  for (; h < m_; h <<= 1) {
    const T* wr = tw_re_.data() + h;
    const T* wi = tw_im_.data() + h;
    for (std::size_t base = 0; base < m_; base += 2 * h) {
      T* ar = re + base;
      T* ai = im + base;
      T* br = ar + h;
      T* bi = ai + h;
      DF_INDEPENDENT_ITERATIONS
      for (std::size_t j = 0; j < h; ++j) {  // butterfly(), written out (so it vectorises)
        const T w_r = wr[j], w_i = sign * wi[j];
        const T tr = w_r * br[j] - w_i * bi[j];
        const T ti = w_r * bi[j] + w_i * br[j];
        br[j] = ar[j] - tr;
        bi[j] = ai[j] - ti;
        ar[j] += tr;
        ai[j] += ti;
      }
    }
  }
}

template <typename T>
void RealFft<T>::forward(const T* in, T* re, T* im) {
  // ref: real FFT of size n through one complex FFT of size n/2 (z[j] = x[2j] + i x[2j+1]),
  // X[k] = (Z[k] + conj Z[m-k]) / 2 - i/2 (Z[k] - conj Z[m-k]) e^{-2 pi i k / n}.
  T* zr = zr_.data();
  T* zi = zi_.data();
  for (std::size_t j = 0; j < m_; ++j) {
    zr[j] = in[2 * j];
    zi[j] = in[2 * j + 1];
  }
  fft_.run(zr, zi, false);
  re[0] = zr[0] + zi[0];
  im[0] = 0;
  re[m_] = zr[0] - zi[0];
  im[m_] = 0;
  for (std::size_t k = 1; k < m_; ++k) {
    const T ar = zr[k], ai = zi[k];
    const T br = zr[m_ - k], bi = -zi[m_ - k];  // conj Z[m-k]
    const T er = T(0.5) * (ar + br), ei = T(0.5) * (ai + bi);
    const T dr = T(0.5) * (ar - br), di = T(0.5) * (ai - bi);
    // -i * d * w
    const T wr = post_re_[k], wi = post_im_[k];
    const T pr = dr * wr - di * wi, pi = dr * wi + di * wr;
    re[k] = er + pi;
    im[k] = ei - pr;
  }
}

template <typename T>
void RealFft<T>::inverse(const T* re, const T* im, T* out) {
  // ref: inverse of forward(): rebuild Z[k] = E[k] + i D[k] conj(w)... from X, one complex
  // inverse FFT of size n/2, then de-interleave.
  T* zr = zr_.data();
  T* zi = zi_.data();
  for (std::size_t k = 0; k < m_; ++k) {
    // E = (X[k] + conj X[m-k]) / 2 ; O = (X[k] - conj X[m-k]) / 2 * e^{+2 pi i k/n} ; Z = E + i O
    const T xr = re[k], xi = im[k];
    const T yr = re[m_ - k], yi = -im[m_ - k];
    const T er = xr + yr, ei = xi + yi;
    const T dr = xr - yr, di = xi - yi;
    const T wr = post_re_[k], wi = -post_im_[k];
    const T orr = dr * wr - di * wi, oi = dr * wi + di * wr;
    zr[k] = er - oi;
    zi[k] = ei + orr;
  }
  fft_.run(zr, zi, true);
  for (std::size_t j = 0; j < m_; ++j) {
    out[2 * j] = zr[j];
    out[2 * j + 1] = zi[j];
  }
}

template class ComplexFft<float>;
template class ComplexFft<double>;
template class RealFft<float>;
template class RealFft<double>;

namespace {
std::size_t bluestein_size(std::size_t n) {
  std::size_t m = 1;
  while (m < 2 * n - 1) m <<= 1;
  return m;
}
}  // namespace

Dft::Dft(std::size_t n)
    : n_(n), pow2_(n >= 1 && (n & (n - 1)) == 0), plan_(pow2_ ? std::max<std::size_t>(n, 1) : bluestein_size(n)) {
  if (pow2_) return;
  const std::size_t m = plan_.size();
  w_re_.resize(n);
  w_im_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned long long sq = (static_cast<unsigned long long>(i) * i) % (2ull * n);
    const double a = -std::numbers::pi * static_cast<double>(sq) / static_cast<double>(n);
    w_re_[i] = std::cos(a);
    w_im_[i] = std::sin(a);
  }
  fb_re_.assign(m, 0.0);
  fb_im_.assign(m, 0.0);
  fb_re_[0] = w_re_[0];
  fb_im_[0] = -w_im_[0];
  for (std::size_t i = 1; i < n; ++i) {
    fb_re_[i] = fb_re_[m - i] = w_re_[i];
    fb_im_[i] = fb_im_[m - i] = -w_im_[i];
  }
  plan_.run(fb_re_.data(), fb_im_.data(), false);
}

std::vector<std::complex<double>> Dft::complex_dft(const std::vector<std::complex<double>>& x) const {
  const std::size_t m = plan_.size();
  std::vector<double> re(m, 0.0), im(m, 0.0);
  std::vector<std::complex<double>> out(n_);
  if (pow2_) {
    for (std::size_t i = 0; i < n_; ++i) re[i] = x[i].real(), im[i] = x[i].imag();
    plan_.run(re.data(), im.data(), false);
    for (std::size_t k = 0; k < n_; ++k) out[k] = {re[k], im[k]};
    return out;
  }
  // X_k = w_k sum_n (x_n w_n) conj(w_{k-n}), w_m = exp(-i pi m^2 / n).
  for (std::size_t i = 0; i < n_; ++i) {
    re[i] = x[i].real() * w_re_[i] - x[i].imag() * w_im_[i];
    im[i] = x[i].real() * w_im_[i] + x[i].imag() * w_re_[i];
  }
  plan_.run(re.data(), im.data(), false);
  for (std::size_t i = 0; i < m; ++i) {
    const double r = re[i] * fb_re_[i] - im[i] * fb_im_[i];
    im[i] = re[i] * fb_im_[i] + im[i] * fb_re_[i];
    re[i] = r;
  }
  plan_.run(re.data(), im.data(), true);
  const double inv = 1.0 / static_cast<double>(m);
  for (std::size_t k = 0; k < n_; ++k)
    out[k] = {(re[k] * w_re_[k] - im[k] * w_im_[k]) * inv, (re[k] * w_im_[k] + im[k] * w_re_[k]) * inv};
  return out;
}

void Dft::real_pair(const std::vector<double>& x, const std::vector<double>& y, std::vector<std::complex<double>>& fx,
                    std::vector<std::complex<double>>& fy) const {
  std::vector<std::complex<double>> z(n_);
  for (std::size_t i = 0; i < n_; ++i) z[i] = {x[i], y[i]};
  const std::vector<std::complex<double>> f = complex_dft(z);
  fx.resize(n_);
  fy.resize(n_);
  for (std::size_t k = 0; k < n_; ++k) {
    const std::complex<double> a = f[k], b = std::conj(f[(n_ - k) % n_]);
    fx[k] = 0.5 * (a + b);
    const std::complex<double> d = a - b;  // = 2i Y_k
    fy[k] = {0.5 * d.imag(), -0.5 * d.real()};
  }
}

}  // namespace df

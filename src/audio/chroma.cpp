#include "audio/chroma.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace df::audio {

double hz_to_octs(double hz, double tuning, int bins_per_octave) {
  const double a440 = 440.0 * std::pow(2.0, tuning / bins_per_octave);  // ref: librosa hz_to_octs
  return std::log2(hz / (a440 / 16.0));
}

Filterbank chroma_filterbank(double sr, int n_fft, int n_chroma, double tuning, double ctroct,
                             std::optional<double> octwidth, bool base_c) {
  if (sr <= 0 || n_fft < 2 || n_chroma < 1) throw internal_error("chroma_filterbank: bad parameters");
  // ref: librosa 0.10 filters.chroma (all in float64, cast to float32 at the end).
  const int n = n_fft;
  std::vector<double> frqbins(n), binwidth(n);
  for (int k = 1; k < n; ++k) {
    const double f = sr * k / n;  // ref: np.linspace(0, sr, n_fft, endpoint=False)[1:]
    frqbins[k] = n_chroma * hz_to_octs(f, tuning, n_chroma);
  }
  frqbins[0] = frqbins[1] - 1.5 * n_chroma;  // ref: 0 Hz bin = 1.5 octaves below bin 1
  for (int k = 0; k + 1 < n; ++k) binwidth[k] = std::max(frqbins[k + 1] - frqbins[k], 1.0);
  binwidth[n - 1] = 1.0;
  const double n_chroma2 = std::nearbyint(n_chroma / 2.0);  // ref: np.round(n_chroma / 2)
  std::vector<double> wts(static_cast<std::size_t>(n_chroma) * n);
  for (int c = 0; c < n_chroma; ++c) {
    for (int k = 0; k < n; ++k) {
      // ref: D = remainder(frqbins - c + n_chroma2 + 10 n_chroma, n_chroma) - n_chroma2
      const double a = frqbins[k] - c + n_chroma2 + 10.0 * n_chroma;
      double r = std::fmod(a, static_cast<double>(n_chroma));
      if (r < 0) r += n_chroma;  // np.remainder has the divisor's sign
      const double d = r - n_chroma2;
      const double z = 2.0 * d / binwidth[k];
      wts[static_cast<std::size_t>(c) * n + k] = std::exp(-0.5 * z * z);
    }
  }
  // ref: util.normalize(wts, norm=2, axis=0): unit L2 per column; columns below tiny untouched.
  for (int k = 0; k < n; ++k) {
    double s = 0;
    for (int c = 0; c < n_chroma; ++c) s += wts[static_cast<std::size_t>(c) * n + k] * wts[static_cast<std::size_t>(c) * n + k];
    const double norm = std::sqrt(s);
    if (norm < 2.2250738585072014e-308) continue;
    for (int c = 0; c < n_chroma; ++c) wts[static_cast<std::size_t>(c) * n + k] /= norm;
  }
  if (octwidth) {
    // ref: wts *= exp(-0.5 ((frqbins / n_chroma - ctroct) / octwidth)^2)
    for (int k = 0; k < n; ++k) {
      const double z = (frqbins[k] / n_chroma - ctroct) / *octwidth;
      const double g = std::exp(-0.5 * z * z);
      for (int c = 0; c < n_chroma; ++c) wts[static_cast<std::size_t>(c) * n + k] *= g;
    }
  }
  const int roll = base_c ? 3 * (n_chroma / 12) : 0;  // ref: np.roll(wts, -3 * (n_chroma // 12), axis=0)
  Filterbank fb;
  fb.rows = n_chroma;
  fb.cols = 1 + n_fft / 2;
  fb.weights.resize(static_cast<std::size_t>(fb.rows) * fb.cols);
  for (int c = 0; c < n_chroma; ++c) {
    const int src = (c + roll) % n_chroma;
    for (int k = 0; k < fb.cols; ++k) {
      fb.weights[static_cast<std::size_t>(c) * fb.cols + k] = static_cast<float>(wts[static_cast<std::size_t>(src) * n + k]);
    }
  }
  fb.finalize_ranges();
  return fb;
}

double pitch_tuning(const std::vector<double>& frequencies, double resolution, int bins_per_octave) {
  // ref: librosa 0.10 core/pitch.py pitch_tuning
  const int nbins = static_cast<int>(std::ceil(1.0 / resolution));
  std::vector<double> edges(nbins + 1);
  const double step = 1.0 / nbins;  // ref: np.linspace(-0.5, 0.5, nbins + 1)
  for (int i = 0; i <= nbins; ++i) edges[i] = i * step + -0.5;
  edges[nbins] = 0.5;
  std::vector<long long> counts(nbins, 0);
  bool any = false;
  for (double f : frequencies) {
    if (!(f > 0)) continue;
    any = true;
    // ref: residual = mod(bins_per_octave * hz_to_octs(f), 1.0); residual >= 0.5 -> -= 1
    const double v = bins_per_octave * hz_to_octs(f);
    double r = v - std::floor(v);
    if (r >= 1.0) r -= 1.0;
    if (r >= 0.5) r -= 1.0;
    // ref: np.histogram: bins [e_i, e_{i+1}), the last one closed.
    if (r < edges[0] || r > edges[nbins]) continue;
    int idx = static_cast<int>(std::upper_bound(edges.begin(), edges.end(), r) - edges.begin()) - 1;
    if (idx >= nbins) idx = nbins - 1;
    ++counts[idx];
  }
  if (!any) return 0.0;
  const int best = static_cast<int>(std::max_element(counts.begin(), counts.end()) - counts.begin());
  return edges[best];
}

TuningEstimator::TuningEstimator(double sr, int n_fft, int bpo)
    : sr_(sr), n_fft_(n_fft), bins_(1 + n_fft / 2), bpo_(bpo) {
  // ref: librosa 0.10 piptrack: freq_mask = (fmin <= f) & (f < fmax), fmin 150, fmax min(4000, sr/2)
  const double fmin = 150.0, fmax = std::min(4000.0, sr / 2.0);
  kmin_ = bins_;
  kmax_ = 0;
  for (int k = 0; k < bins_; ++k) {
    const double f = k * sr / n_fft;
    if (fmin <= f && f < fmax) {
      kmin_ = std::min(kmin_, k);
      kmax_ = k + 1;
    }
  }
  // localmax needs both neighbours; the edge bins can never be peaks there (shift = 0 anyway).
  kmin_ = std::max(kmin_, 1);
  masked_.resize(bins_);
}

void TuningEstimator::add_frame(const float* s) {
  // ref: librosa 0.10 piptrack(S=power, threshold=0.1, ref=np.max):
  //   peaks: freq_mask & localmax(S * (S > 0.1 * max_f S)) along frequency
  //   shift = parabolic interpolation (0 at the edges or when |b| >= |a|)
  //   pitch = (k + shift) * sr / n_fft, mag = S[k] + 0.5 * gradient(S)[k] * shift
  if (kmax_ <= kmin_) return;
  float mx = 0.0f;
  for (int k = 0; k < bins_; ++k) mx = std::max(mx, s[k]);
  const float ref = 0.1f * mx;
  const int lo = std::max(kmin_ - 1, 0), hi = std::min(kmax_ + 1, bins_);
  for (int k = lo; k < hi; ++k) masked_[k] = s[k] > ref ? s[k] : 0.0f;
  const int kend = std::min(kmax_, bins_ - 1);
  for (int k = kmin_; k < kend; ++k) {
    if (!(masked_[k] > masked_[k - 1] && masked_[k] >= masked_[k + 1])) continue;
    const float a = s[k + 1] + s[k - 1] - 2.0f * s[k];
    const float b = (s[k + 1] - s[k - 1]) / 2.0f;
    const float shift = std::abs(b) >= std::abs(a) ? 0.0f : -b / a;
    const float grad = (s[k + 1] - s[k - 1]) / 2.0f;  // ref: np.gradient interior
    const float pitch = (static_cast<float>(k) + shift) * static_cast<float>(sr_) / static_cast<float>(n_fft_);
    const float mag = s[k] + 0.5f * grad * shift;
    pitch_hz_.push_back(pitch);
    mags_.push_back(mag);
  }
}

void TuningEstimator::append(const TuningEstimator& later) {
  pitch_hz_.insert(pitch_hz_.end(), later.pitch_hz_.begin(), later.pitch_hz_.end());
  mags_.insert(mags_.end(), later.mags_.begin(), later.mags_.end());
}

double TuningEstimator::estimate() const {
  // ref: librosa 0.10 estimate_tuning: threshold = median(mag[pitch > 0]);
  //   pitch_tuning(pitch[(mag >= threshold) & (pitch > 0)])
  std::vector<float> pos;
  pos.reserve(mags_.size());
  for (std::size_t i = 0; i < mags_.size(); ++i) if (pitch_hz_[i] > 0) pos.push_back(mags_[i]);
  if (pos.empty()) return 0.0;
  float threshold;  // np.median of a float32 array (float32 mean of the two middle values)
  const std::size_t n = pos.size(), mid = n / 2;
  std::nth_element(pos.begin(), pos.begin() + mid, pos.end());
  if (n % 2 == 1) {
    threshold = pos[mid];
  } else {
    const float upper = pos[mid];
    const float lower = *std::max_element(pos.begin(), pos.begin() + mid);
    threshold = (lower + upper) / 2.0f;
  }
  std::vector<double> freqs;
  freqs.reserve(n / 2 + 1);
  for (std::size_t i = 0; i < mags_.size(); ++i) {
    if (pitch_hz_[i] > 0 && mags_[i] >= threshold) freqs.push_back(pitch_hz_[i]);
  }
  return pitch_tuning(freqs, 0.01, bpo_);
}

}  // namespace df::audio

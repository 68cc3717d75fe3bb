#include "audio/onset.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "audio/fft.h"
#include "audio/stft.h"
#include "base/error.h"

namespace df::audio {

std::vector<float> onset_strength_from_db(const float* s, std::size_t frames, int bands,
                                          const OnsetOptions& o) {
  // ref: librosa 0.10 onset.onset_strength_multi:
  //   onset_env = max(0, S[:, lag:] - S[:, :-lag]); aggregate over bands;
  //   pad (lag + n_fft // (2 hop) if center) zeros in front; detrend; truncate to the frames.
  if (o.lag < 1) throw internal_error("onset_strength: lag must be >= 1");
  const std::size_t lag = static_cast<std::size_t>(o.lag);
  const std::size_t pad = lag + (o.center ? static_cast<std::size_t>(o.n_fft / (2 * o.hop)) : 0);
  const std::size_t n_diff = frames > lag ? frames - lag : 0;
  std::vector<float> env(pad + n_diff, 0.0f);
  const int stride = bands;
  if (o.bands_used > 0 && o.bands_used < bands) bands = o.bands_used;
  std::vector<float> d(bands);
  for (std::size_t t = 0; t < n_diff; ++t) {
    const float* cur = s + (t + lag) * stride;
    const float* prev = s + t * stride;
    for (int b = 0; b < bands; ++b) d[b] = std::max(0.0f, cur[b] - prev[b]);
    float v;
    if (o.aggregate == Aggregate::kMean) {
      double acc = 0;
      for (int b = 0; b < bands; ++b) acc += d[b];
      v = static_cast<float>(acc / bands);
    } else {
      // ref: np.median: mean of the two middle values for an even count
      const int mid = bands / 2;
      std::nth_element(d.begin(), d.begin() + mid, d.end());
      if (bands % 2 == 1) {
        v = d[mid];
      } else {
        const float lower = *std::max_element(d.begin(), d.begin() + mid);
        v = (lower + d[mid]) / 2.0f;
      }
    }
    env[pad + t] = v;
  }
  if (o.detrend) {
    // ref: scipy.signal.lfilter([1, -1], [1, -0.99], onset_env)
    double prev_x = 0, prev_y = 0;
    for (float& x : env) {
      const double y = x - prev_x + 0.99 * prev_y;
      prev_x = x;
      prev_y = y;
      x = static_cast<float>(y);
    }
  }
  if (o.center && env.size() > frames) env.resize(frames);
  return env;
}

long long time_to_frames(double t, double sr, int hop) {
  // ref: librosa 0.10 time_to_samples = (t * sr).astype(int); samples_to_frames = floor(s / hop)
  const long long samples = static_cast<long long>(t * sr);
  return static_cast<long long>(std::floor(static_cast<double>(samples) / hop));
}

double estimate_tempo(const std::vector<float>& onset, double sr, int hop, const TempoOptions& o) {
  const std::size_t n = onset.size();
  if (n == 0) return 0.0;
  if (o.start_bpm <= 0) throw internal_error("estimate_tempo: start_bpm must be positive");
  const long long wl = time_to_frames(o.ac_size_s, sr, hop);
  if (wl < 1) throw internal_error("estimate_tempo: ac_size gives an empty window");
  const std::size_t win = static_cast<std::size_t>(wl);
  // ref: librosa 0.10 tempogram(center=True, window='hann', norm=inf):
  //   pad win//2 each side with np.pad(mode='linear_ramp', end_values=0); frames of win at hop 1,
  //   the first n kept; Hann (periodic) window; autocorrelate (FFT of 2 win - 1, |.|^2, inverse,
  //   lags 0..win-1); normalise each frame by its max |.| (frames below tiny left alone).
  const std::size_t half = win / 2;
  std::vector<double> padded(n + 2 * half);
  const double first = onset.front(), last = onset.back();
  for (std::size_t i = 0; i < half; ++i) {
    padded[i] = first * static_cast<double>(i) / static_cast<double>(half);                 // ref: linspace(0, x[0], half, endpoint=False)
    padded[n + 2 * half - 1 - i] = last * static_cast<double>(i) / static_cast<double>(half);  // reversed ramp
  }
  // numpy's linear_ramp works in the array's dtype (float32 here): round like it
  for (std::size_t i = 0; i < half; ++i) {
    padded[i] = static_cast<float>(padded[i]);
    padded[n + 2 * half - 1 - i] = static_cast<float>(padded[n + 2 * half - 1 - i]);
  }
  for (std::size_t i = 0; i < n; ++i) padded[half + i] = onset[i];
  std::size_t nfft = 1;
  while (nfft < 2 * win - 1) nfft <<= 1;
  RealFft<double> fft(nfft);
  std::vector<double> hann(win);
  for (std::size_t j = 0; j < win; ++j) hann[j] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * j / win);
  std::vector<double> buf(nfft), re(nfft / 2 + 1), im(nfft / 2 + 1), ac(nfft), mean_ac(win, 0.0);
  const std::size_t n_frames = std::min(n, padded.size() >= win ? padded.size() - win + 1 : 0);
  for (std::size_t t = 0; t < n_frames; ++t) {
    std::fill(buf.begin(), buf.end(), 0.0);
    bool nonzero = false;
    for (std::size_t j = 0; j < win; ++j) {
      buf[j] = padded[t + j] * hann[j];
      nonzero |= buf[j] != 0.0;
    }
    if (!nonzero) continue;  // an all-zero frame adds zeros to the mean
    fft.forward(buf.data(), re.data(), im.data());
    for (std::size_t k = 0; k < re.size(); ++k) {
      re[k] = re[k] * re[k] + im[k] * im[k];
      im[k] = 0.0;
    }
    fft.inverse(re.data(), im.data(), ac.data());
    double mx = 0.0;
    for (std::size_t k = 0; k < win; ++k) mx = std::max(mx, std::abs(ac[k]));
    const double scale = mx < std::numeric_limits<float>::min() ? 1.0 : 1.0 / mx;
    for (std::size_t k = 0; k < win; ++k) mean_ac[k] += ac[k] * scale;
  }
  // ref: aggregate = np.mean over frames
  for (double& v : mean_ac) v /= static_cast<double>(n);
  // ref: tempo_frequencies: bpm[k] = 60 sr / (hop k), bpm[0] = inf;
  //   logprior = -0.5 ((log2 bpm - log2 start_bpm) / std_bpm)^2; lags before the first
  //   bpm < max_tempo get -inf; best = argmax(log1p(1e6 ac) + logprior)
  std::size_t max_idx = 0;
  if (o.max_tempo_bpm > 0) {
    max_idx = win;  // np.argmax of an all-False mask is 0
    for (std::size_t k = 1; k < win; ++k) {
      if (60.0 * sr / (hop * static_cast<double>(k)) < o.max_tempo_bpm) {
        max_idx = k;
        break;
      }
    }
    if (max_idx == win) max_idx = 0;
  }
  // Lags whose mean autocorrelation is below -1e-6 give log1p(< -1) = NaN. np.argmax would pick
  // the first NaN (librosa 0.10 returns e.g. 1364 BPM for the detrended MATLAB reference
  // envelope); we skip NaN lags instead (np.nanargmax). Our own envelopes are non-negative
  // (spectral flux), so their autocorrelation is too and the two agree on them.
  double best_v = -std::numeric_limits<double>::infinity();
  std::size_t best = 0;
  bool any_finite_or_inf = false;
  for (std::size_t k = 0; k < win; ++k) {
    double logprior;
    if (k == 0 || k < max_idx) {
      logprior = -std::numeric_limits<double>::infinity();
    } else {
      const double bpm = 60.0 * sr / (hop * static_cast<double>(k));
      const double z = (std::log2(bpm) - std::log2(o.start_bpm)) / o.std_bpm;
      logprior = -0.5 * z * z;
    }
    const double v = std::log1p(1e6 * mean_ac[k]) + logprior;
    if (std::isnan(v)) continue;
    if (!any_finite_or_inf || v > best_v) {
      best_v = v;
      best = k;
      any_finite_or_inf = true;
    }
  }
  if (best == 0) return 0.0;
  double lag = static_cast<double>(best);
  if (o.refine && best + 1 < win) {
    // Vertex of the parabola through (k-1, k, k+1) of the mean autocorrelation, when k is a
    // strict local peak of it (otherwise the quantised lag stays).
    const double y0 = mean_ac[best - 1], y1 = mean_ac[best], y2 = mean_ac[best + 1];
    const double den = y0 - 2.0 * y1 + y2;
    if (den < 0 && y1 >= y0 && y1 >= y2) lag += std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5);
  }
  return 60.0 * sr / (hop * lag);
}

}  // namespace df::audio

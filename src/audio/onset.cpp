#include "audio/onset.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>

#include "base/fft.h"
#include "base/parallel.h"
#include "audio/stft.h"
#include "base/error.h"
#include "base/progress.h"

namespace df::audio {

void OnsetOptions::validate() const {
  if (lag < 1) throw usage_error("onset options: lag ", lag, " must be >= 1");
  if (n_fft < 2) throw usage_error("onset options: n_fft ", n_fft, " must be >= 2");
  if (hop < 1) throw usage_error("onset options: hop ", hop, " must be >= 1");
  if (bands_used < 0) throw usage_error("onset options: bands_used ", bands_used, " must be >= 0 (0: all)");
}

void TempoOptions::validate() const {
  if (!(std::isfinite(start_bpm) && start_bpm > 0)) throw usage_error("tempo options: start_bpm ", start_bpm, " must be > 0");
  if (!(std::isfinite(std_bpm) && std_bpm > 0)) throw usage_error("tempo options: std_bpm ", std_bpm, " must be > 0");
  if (!(std::isfinite(ac_size_s) && ac_size_s > 0)) throw usage_error("tempo options: ac_size_s ", ac_size_s, " must be > 0");
  if (!std::isfinite(max_tempo_bpm)) throw usage_error("tempo options: max_tempo_bpm must be finite");
}

std::vector<float> onset_strength_from_db(const float* s, std::size_t frames, int bands,
                                          const OnsetOptions& o) {
  o.validate();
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

namespace {

// The tempogram's frames (ref: librosa 0.10 tempogram(center=True, window='hann', norm=inf)):
// the envelope padded by win/2 each side (np.pad mode='linear_ramp', end_values=0), frames of
// win at hop 1, a periodic Hann window, the autocorrelation (FFT of 2 win - 1, |.|^2, inverse,
// lags 0..win-1), each frame normalised by its max |.| (frames below tiny left alone).
class Tempogram {
 public:
  Tempogram(const std::vector<float>& onset, std::size_t win) : n_(onset.size()), win_(win), half_(win / 2) {
    padded_.resize(n_ + 2 * half_);
    const double first = onset.front(), last = onset.back();
    for (std::size_t i = 0; i < half_; ++i) {
      padded_[i] = first * static_cast<double>(i) / static_cast<double>(half_);                  // ref: linspace(0, x[0], half, endpoint=False)
      padded_[n_ + 2 * half_ - 1 - i] = last * static_cast<double>(i) / static_cast<double>(half_);  // reversed ramp
    }
    // numpy's linear_ramp works in the array's dtype (float32 here): round like it
    for (std::size_t i = 0; i < half_; ++i) {
      padded_[i] = static_cast<float>(padded_[i]);
      padded_[n_ + 2 * half_ - 1 - i] = static_cast<float>(padded_[n_ + 2 * half_ - 1 - i]);
    }
    for (std::size_t i = 0; i < n_; ++i) padded_[half_ + i] = onset[i];
    nfft_ = 1;
    while (nfft_ < 2 * win_ - 1) nfft_ <<= 1;
    fft_ = std::make_unique<RealFft<double>>(nfft_);
    hann_.resize(win_);
    for (std::size_t j = 0; j < win_; ++j) hann_[j] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * j / win_);
    buf_.resize(nfft_), re_.resize(nfft_ / 2 + 1), im_.resize(nfft_ / 2 + 1), ac_.resize(nfft_);
    frames_ = std::min(n_, padded_.size() >= win_ ? padded_.size() - win_ + 1 : 0);
  }
  // A copy with a plan and scratch of its own (for another thread).
  Tempogram(const Tempogram& o)
      : n_(o.n_), win_(o.win_), half_(o.half_), nfft_(o.nfft_), frames_(o.frames_), padded_(o.padded_),
        hann_(o.hann_), buf_(o.buf_), re_(o.re_), im_(o.im_), ac_(o.ac_), fft_(std::make_unique<RealFft<double>>(o.nfft_)) {}
  Tempogram& operator=(const Tempogram&) = delete;
  std::size_t frames() const { return frames_; }
  // Frame t's normalised autocorrelation (win lags) into row; false (row untouched) for an
  // all-zero frame.
  bool frame_row(std::size_t t, double* row) {
    std::fill(buf_.begin(), buf_.end(), 0.0);
    bool nonzero = false;
    for (std::size_t j = 0; j < win_; ++j) {
      buf_[j] = padded_[t + j] * hann_[j];
      nonzero |= buf_[j] != 0.0;
    }
    if (!nonzero) return false;  // an all-zero frame adds zeros to the mean
    fft_->forward(buf_.data(), re_.data(), im_.data());
    for (std::size_t k = 0; k < re_.size(); ++k) {
      re_[k] = re_[k] * re_[k] + im_[k] * im_[k];
      im_[k] = 0.0;
    }
    fft_->inverse(re_.data(), im_.data(), ac_.data());
    double mx = 0.0;
    for (std::size_t k = 0; k < win_; ++k) mx = std::max(mx, std::abs(ac_[k]));
    const double scale = mx < std::numeric_limits<float>::min() ? 1.0 : 1.0 / mx;
    for (std::size_t k = 0; k < win_; ++k) row[k] = ac_[k] * scale;
    return true;
  }
  // Adds frame t's row to acc; false for an all-zero frame.
  bool add_frame(std::size_t t, std::vector<double>& acc) {
    if (!frame_row(t, ac_.data())) return false;
    for (std::size_t k = 0; k < win_; ++k) acc[k] += ac_[k];
    return true;
  }
  std::size_t window() const { return win_; }

 private:
  std::size_t n_, win_, half_, nfft_ = 0, frames_ = 0;
  std::vector<double> padded_, hann_, buf_, re_, im_, ac_;
  std::unique_ptr<RealFft<double>> fft_;
};

// The sum over every frame of the tempogram's rows (Tempogram::add_frame for t = 0, 1, ...), the
// rows of each block of frames computed on up to kTempogramThreads threads and then added in
// frame order: the sum of the sequential loop, bit for bit. The FFTs are the beat tracker's
// slowest step (2.5 s of its 2.6 s for a 1-hour song; 10 ms of a 30 s song's 11 ms). Small
// blocks: their rows are reused memory (blocks of 1024 frames, 3 MB, made the 30 s song's beats
// slower on two threads than on one: the fresh pages' faults). `report`: the "beats" progress.
constexpr int kTempogramThreads = 4;
constexpr std::size_t kTempogramBlock = 128;  // frames per block: 0.4 MB of rows at the 384 lags of 8.9 s

std::vector<double> tempogram_sum(Tempogram& tg, bool report) {
  const std::size_t win = tg.window(), frames = tg.frames();
  std::vector<double> acc(win, 0.0);
  const auto threads = static_cast<unsigned>(hardware_workers(kTempogramThreads));
  if (threads == 1 || frames < kTempogramBlock) {
    for (std::size_t t = 0; t < frames; ++t) {
      if (report && t % 4096 == 0) report_progress("beats", static_cast<double>(t), static_cast<double>(frames));
      tg.add_frame(t, acc);
    }
    return acc;
  }
  std::vector<Tempogram> helpers(threads - 1, tg);  // each thread its own FFT plan and scratch
  const std::size_t block = std::min(kTempogramBlock, frames);
  std::vector<double> rows(block * win);
  std::vector<char> nonzero(block);
  for (std::size_t b0 = 0; b0 < frames; b0 += block) {
    if (report) report_progress("beats", static_cast<double>(b0), static_cast<double>(frames));
    const std::size_t n = std::min(block, frames - b0);
    in_parallel(n, static_cast<int>(threads), [&](std::size_t begin, std::size_t end, int w) {
      Tempogram& g = w == 0 ? tg : helpers[static_cast<std::size_t>(w) - 1];
      for (std::size_t i = begin; i < end; ++i) nonzero[i] = g.frame_row(b0 + i, rows.data() + i * win);
    });
    for (std::size_t i = 0; i < n; ++i)
      if (nonzero[i])
        for (std::size_t k = 0; k < win; ++k) acc[k] += rows[i * win + k];
  }
  return acc;
}

// The tempo of a mean autocorrelation (win lags): ref: tempo_frequencies: bpm[k] = 60 sr / (hop k),
// bpm[0] = inf; logprior = -0.5 ((log2 bpm - log2 start_bpm) / std_bpm)^2; lags before the
// first bpm < max_tempo get -inf; best = argmax(log1p(1e6 ac) + logprior). 0 when none.
double tempo_of(const std::vector<double>& mean_ac, double sr, int hop, const TempoOptions& o) {
  const std::size_t win = mean_ac.size();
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

std::size_t window_frames(double ac_size_s, double sr, int hop) {
  const long long wl = time_to_frames(ac_size_s, sr, hop);
  if (wl < 1) throw internal_error("estimate_tempo: ac_size gives an empty window");
  return static_cast<std::size_t>(wl);
}

}  // namespace

double estimate_tempo(const std::vector<float>& onset, double sr, int hop, const TempoOptions& o) {
  const std::size_t n = onset.size();
  o.validate();
  if (n == 0) return 0.0;
  const std::size_t win = window_frames(o.ac_size_s, sr, hop);
  Tempogram tg(onset, win);
  std::vector<double> mean_ac = tempogram_sum(tg, true);
  // ref: aggregate = np.mean over frames
  for (double& v : mean_ac) v /= static_cast<double>(n);
  return tempo_of(mean_ac, sr, hop, o);
}

double tempo_strength(const std::vector<float>& onset, double sr, int hop, double bpm, const TempoOptions& o) {
  o.validate();
  const std::size_t n = onset.size();
  if (n == 0 || !(bpm > 0)) return 0.0;
  const std::size_t win = window_frames(o.ac_size_s, sr, hop);
  Tempogram tg(onset, win);
  std::vector<double> mean_ac = tempogram_sum(tg, false);
  for (double& v : mean_ac) v /= static_cast<double>(n);
  const double lag = 60.0 * sr / (hop * bpm);
  const auto k = static_cast<std::size_t>(std::floor(lag));
  if (k + 1 >= win) return 0.0;
  const double f = lag - static_cast<double>(k);
  return (1 - f) * mean_ac[k] + f * mean_ac[k + 1];
}

std::vector<double> local_tempo(const std::vector<float>& onset, double sr, int hop, const TempoOptions& o,
                                double step_s, double span_s) {
  const std::size_t n = onset.size();
  o.validate();
  if (n == 0) return {};
  const std::size_t win = window_frames(o.ac_size_s, sr, hop);
  const double rate = sr / hop;
  const std::size_t step = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(step_s * rate)));
  const long long reach = std::max<long long>(0, std::llround(0.5 * span_s * rate / static_cast<double>(step)));
  Tempogram tg(onset, win);
  // One autocorrelation per step (the frame at its centre), then the mean over the span.
  const std::size_t blocks = (tg.frames() + step - 1) / step;
  std::vector<std::vector<double>> ac(blocks, std::vector<double>(win, 0.0));
  std::vector<char> nonzero(blocks, 0);
  for (std::size_t b = 0; b < blocks; ++b) nonzero[b] = tg.add_frame(std::min(tg.frames() - 1, b * step + step / 2), ac[b]);
  std::vector<double> out(blocks, 0.0), mean(win);
  for (std::size_t b = 0; b < blocks; ++b) {
    std::fill(mean.begin(), mean.end(), 0.0);
    const long long lo = std::max<long long>(0, static_cast<long long>(b) - reach);
    const long long hi = std::min<long long>(static_cast<long long>(blocks) - 1, static_cast<long long>(b) + reach);
    int count = 0;
    for (long long i = lo; i <= hi; ++i) {
      if (!nonzero[static_cast<std::size_t>(i)]) continue;
      for (std::size_t k = 0; k < win; ++k) mean[k] += ac[static_cast<std::size_t>(i)][k];
      ++count;
    }
    if (count == 0) continue;
    for (double& v : mean) v /= count;
    out[b] = tempo_of(mean, sr, hop, o);
  }
  return out;
}

}  // namespace df::audio

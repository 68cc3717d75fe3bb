#include "audio/mel.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace df::audio {

void Filterbank::finalize_ranges() {
  first.assign(rows, 0);
  last.assign(rows, 0);
  for (int r = 0; r < rows; ++r) {
    int f = cols, l = 0;
    for (int c = 0; c < cols; ++c) {
      if (at(r, c) != 0.0f) {
        f = std::min(f, c);
        l = c + 1;
      }
    }
    first[r] = f < l ? f : 0;
    last[r] = f < l ? l : 0;
  }
}

void Filterbank::apply(const float* in, float* out) const {
  for (int r = 0; r < rows; ++r) {
    const float* w = weights.data() + static_cast<std::size_t>(r) * cols;
    float acc = 0.0f;
    for (int c = first[r]; c < last[r]; ++c) acc += w[c] * in[c];
    out[r] = acc;
  }
}

void Filterbank::SpectraBlock::fill(const float* in, int n_, int cols_, std::size_t stride) {
  if (n_ < 1 || n_ > kBlock) throw internal_error("SpectraBlock::fill: ", n_, " spectra");
  n = n_;
  cols = cols_;
  v.resize(static_cast<std::size_t>(cols) * kBlock);
  for (int k = 0; k < kBlock; ++k) {
    const float* row = in + static_cast<std::size_t>(std::min(k, n - 1)) * stride;
    for (int c = 0; c < cols; ++c) v[static_cast<std::size_t>(c) * kBlock + k] = row[c];
  }
}

void Filterbank::apply_block(const SpectraBlock& b, float* out) const {
  if (b.cols != cols) throw internal_error("Filterbank::apply_block: ", b.cols, " bins for ", cols);
  for (int r = 0; r < rows; ++r) {
    const float* w = weights.data() + static_cast<std::size_t>(r) * cols;
    float acc[kBlock] = {};
    for (int c = first[r]; c < last[r]; ++c) {
      const float* s = b.v.data() + static_cast<std::size_t>(c) * kBlock;
      for (int k = 0; k < kBlock; ++k) acc[k] += w[c] * s[k];
    }
    for (int k = 0; k < b.n; ++k) out[static_cast<std::size_t>(k) * rows + r] = acc[k];
  }
}

namespace {
constexpr double kFsp = 200.0 / 3.0;       // ref: librosa hz_to_mel f_sp
constexpr double kMinLogHz = 1000.0;        // ref: librosa hz_to_mel min_log_hz
constexpr double kMinLogMel = kMinLogHz / kFsp;
const double kLogStep = std::log(6.4) / 27.0;
}  // namespace

double hz_to_mel(double hz, bool htk) {
  if (htk) return 2595.0 * std::log10(1.0 + hz / 700.0);  // ref: librosa hz_to_mel htk=True
  // ref: librosa 0.10 hz_to_mel (Slaney)
  if (hz >= kMinLogHz) return kMinLogMel + std::log(hz / kMinLogHz) / kLogStep;
  return hz / kFsp;
}

double mel_to_hz(double mel, bool htk) {
  if (htk) return 700.0 * (std::pow(10.0, mel / 2595.0) - 1.0);  // ref: librosa mel_to_hz htk
  // ref: librosa 0.10 mel_to_hz (Slaney)
  if (mel >= kMinLogMel) return kMinLogHz * std::exp(kLogStep * (mel - kMinLogMel));
  return kFsp * mel;
}

std::vector<double> mel_frequencies(int n, double fmin, double fmax, bool htk) {
  // ref: librosa 0.10 mel_frequencies = mel_to_hz(linspace(hz_to_mel(fmin), hz_to_mel(fmax), n))
  const double lo = hz_to_mel(fmin, htk), hi = hz_to_mel(fmax, htk);
  std::vector<double> f(n);
  const double step = n > 1 ? (hi - lo) / (n - 1) : 0.0;
  for (int i = 0; i < n; ++i) f[i] = mel_to_hz(i == n - 1 && n > 1 ? hi : lo + i * step, htk);
  return f;
}

Filterbank mel_filterbank(double sr, int n_fft, int n_mels, double fmin, std::optional<double> fmax_opt,
                          bool htk, bool slaney_norm) {
  if (sr <= 0 || n_fft < 2 || n_mels < 1) throw internal_error("mel_filterbank: bad parameters");
  const double fmax = fmax_opt.value_or(sr / 2.0);
  const int cols = 1 + n_fft / 2;
  Filterbank fb;
  fb.rows = n_mels;
  fb.cols = cols;
  fb.weights.assign(static_cast<std::size_t>(n_mels) * cols, 0.0f);
  const std::vector<double> mel_f = mel_frequencies(n_mels + 2, fmin, fmax, htk);
  for (int i = 0; i < n_mels; ++i) {
    // ref: librosa 0.10 filters.mel: lower = -(mel_f[i] - f)/fdiff[i], upper = (mel_f[i+2] - f)/fdiff[i+1]
    const double fdiff0 = mel_f[i + 1] - mel_f[i], fdiff1 = mel_f[i + 2] - mel_f[i + 1];
    const double enorm = slaney_norm ? 2.0 / (mel_f[i + 2] - mel_f[i]) : 1.0;  // ref: norm='slaney'
    for (int k = 0; k < cols; ++k) {
      const double f = k * sr / n_fft;  // ref: librosa fft_frequencies = rfftfreq(n_fft, 1/sr)
      const double lower = -(mel_f[i] - f) / fdiff0;
      const double upper = (mel_f[i + 2] - f) / fdiff1;
      const double w = std::max(0.0, std::min(lower, upper));
      fb.weights[static_cast<std::size_t>(i) * cols + k] = static_cast<float>(static_cast<float>(w) * enorm);
    }
  }
  fb.finalize_ranges();
  return fb;
}

void power_to_db_inplace(float* s, std::size_t n, double amin) {
  // ref: librosa 0.10 power_to_db: 10 log10(max(amin, S)) - 10 log10(max(amin, ref)), ref = 1.
  const float a = static_cast<float>(amin);
  for (std::size_t i = 0; i < n; ++i) s[i] = 10.0f * std::log10(std::max(a, s[i]));
}

void clamp_top_db(float* db, std::size_t n, double top_db) {
  // ref: librosa 0.10 power_to_db: log_spec = max(log_spec, log_spec.max() - top_db)
  if (n == 0) return;
  const float mx = *std::max_element(db, db + n);
  const float floor_db = mx - static_cast<float>(top_db);
  for (std::size_t i = 0; i < n; ++i) db[i] = std::max(db[i], floor_db);
}

}  // namespace df::audio

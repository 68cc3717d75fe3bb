// Mel filterbanks (Slaney and HTK scales, Slaney area norm) and power_to_db, as librosa 0.10
// filters.mel / core.convert / core.spectrum do (../shared/docs/SPECS.md §2.1-2.2).
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

namespace df::audio {

// A rows x cols weight matrix (row-major, float32 like librosa) that also knows, per row, the
// range of non-zero columns, so applying it to a spectrum costs only the non-zero weights.
struct Filterbank {
  int rows = 0, cols = 0;
  std::vector<float> weights;          // rows * cols
  std::vector<int> first, last;        // per row: non-zero columns are [first, last)
  float at(int r, int c) const { return weights[static_cast<std::size_t>(r) * cols + c]; }
  void finalize_ranges();              // recomputes first/last from weights
  // out[r] = sum_c w[r][c] * in[c] (in has cols values, out has rows).
  void apply(const float* in, float* out) const;
  // apply() to up to kBlock spectra at once (SpectraBlock): one weight multiplies every
  // spectrum of the block in one vector operation; each output is the same sum in the same
  // order as apply()'s, so the values are bit for bit apply()'s (the tests check it).
  static constexpr int kBlock = 8;
  struct SpectraBlock {
    int n = 0, cols = 0;
    std::vector<float> v;  // [cols][kBlock], spectrum k in column k (the last one repeated)
    // n (1..kBlock) spectra of cols values, rows `stride` floats apart.
    void fill(const float* in, int n, int cols, std::size_t stride);
  };
  // out gets b.n rows of `rows` values.
  void apply_block(const SpectraBlock& b, float* out) const;
};

// ref: librosa 0.10 core/convert.py hz_to_mel / mel_to_hz (Slaney: linear below 1 kHz at
// 200/3 Hz per mel, log above with step ln(6.4)/27; HTK: 2595 log10(1 + f/700)).
double hz_to_mel(double hz, bool htk = false);
double mel_to_hz(double mel, bool htk = false);
// ref: librosa.mel_frequencies: n points evenly spaced in mel between fmin and fmax, in Hz.
std::vector<double> mel_frequencies(int n, double fmin, double fmax, bool htk = false);

// ref: librosa 0.10 filters.mel(sr, n_fft, n_mels, fmin, fmax, htk, norm='slaney' | None):
// (n_mels) x (1 + n_fft/2) triangular weights. fmax defaults to sr / 2.
Filterbank mel_filterbank(double sr_hz, int n_fft, int n_mels = 128, double fmin_hz = 0.0,
                          std::optional<double> fmax_hz = std::nullopt, bool htk = false,
                          bool slaney_norm = true);

// ref: librosa 0.10 power_to_db with ref=1.0: 10 log10(max(amin, S)) in place. The top_db clamp
// (values below max - top_db raised to it) is global over the array, so it is separate:
void power_to_db_inplace(float* s, std::size_t n, double amin = 1e-10);
void clamp_top_db(float* db, std::size_t n, double top_db = 80.0);

}  // namespace df::audio

// Chroma filterbank and tuning estimation as librosa 0.10 filters.chroma, core.pitch.piptrack,
// estimate_tuning and pitch_tuning do (../shared/docs/SPECS.md §2.5).
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "audio/mel.h"

namespace df::audio {

// ref: librosa 0.10 hz_to_octs: log2(f / (A440 / 16)), A440 = 440 * 2^(tuning / bins_per_octave).
double hz_to_octs(double hz, double tuning = 0.0, int bins_per_octave = 12);

// ref: librosa 0.10 filters.chroma(sr, n_fft, n_chroma, tuning, ctroct, octwidth, norm=2,
// base_c): n_chroma x (1 + n_fft/2). octwidth = nullopt disables the octave weighting.
Filterbank chroma_filterbank(double sr_hz, int n_fft, int n_chroma = 12, double tuning = 0.0,
                             double ctroct = 5.0, std::optional<double> octwidth = 2.0,
                             bool base_c = true);

// ref: librosa 0.10 pitch_tuning(frequencies, resolution=0.01, bins_per_octave): the left edge
// of the most populated histogram bin of the residuals in [-0.5, 0.5). 0 for an empty set.
double pitch_tuning(const std::vector<double>& frequencies_hz, double resolution = 0.01,
                    int bins_per_octave = 12);

// estimate_tuning(S=power spectrogram) accumulated frame by frame: piptrack (fmin 150 Hz,
// fmax min(4000, sr/2), threshold 0.1 of the frame's max) finds the peaks of each frame; the
// pitches whose magnitude is at least the median magnitude vote in pitch_tuning.
class TuningEstimator {
 public:
  TuningEstimator(double sr_hz, int n_fft, int bins_per_octave = 12);
  void add_frame(const float* power);  // 1 + n_fft/2 values
  // The peaks of `later` (frames after this one's, same sr / n_fft) appended: an estimator fed
  // frames [0, a) and one fed [a, b) give, appended, the estimate of one fed [0, b).
  void append(const TuningEstimator& later);
  double estimate() const;             // in fractions of a bin, [-0.5, 0.5)
  std::size_t peak_count() const { return mags_.size(); }

 private:
  double sr_;
  int n_fft_, bins_, bpo_, kmin_, kmax_;  // candidate bins [kmin_, kmax_)
  std::vector<float> pitch_hz_, mags_;
  std::vector<float> masked_;
};

}  // namespace df::audio

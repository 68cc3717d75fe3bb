// Onset strength (spectral flux of a dB mel spectrogram) and tempo estimation as librosa 0.10
// onset.onset_strength_multi and feature.rhythm.tempo / tempogram do (../shared/docs/SPECS.md §1.2, §1.4).
#pragma once

#include <cstddef>
#include <vector>

namespace df::audio {

enum class Aggregate { kMean, kMedian };

struct OnsetOptions {
  int lag = 1;                 // frames
  bool center = true;          // front-pad by lag + n_fft / (2 hop) and truncate to the frames
  int n_fft = 2048;
  int hop = 512;
  bool detrend = false;        // y[n] = x[n] - x[n-1] + 0.99 y[n-1]
  Aggregate aggregate = Aggregate::kMedian;  // beat_track uses the median over bands
  // Aggregate over the first `bands_used` bands only (0: all). A song recorded at a lower rate
  // than the analysis's (8 kHz resampled to 22.05 kHz) has no content above its own Nyquist
  // frequency: those bands are flat at -top_db, their flux is 0, and counted in the median they
  // pull it to the few bands where the loudest onsets are (the tempo then halves).
  int bands_used = 0;
  // Throws usage_error naming the field: lag >= 1, n_fft >= 2, hop >= 1, bands_used >= 0.
  void validate() const;
};

// s_db: frames x bands (frame-major) dB spectrogram, already top_db-clamped (max_size = 1, so
// the reference is S itself). Returns one value per frame.
std::vector<float> onset_strength_from_db(const float* s_db, std::size_t frames, int bands,
                                          const OnsetOptions& options);

struct TempoOptions {
  double start_bpm = 120.0;
  double std_bpm = 1.0;
  double ac_size_s = 8.0;
  double max_tempo_bpm = 320.0;  // <= 0 disables the limit
  // Not in librosa: refine the best lag k by parabolic interpolation of the mean
  // autocorrelation over k-1, k, k+1, so the tempo is no longer quantised to 60 sr / (hop k)
  // (at 22050/512, 170 BPM would otherwise read 172.27 and 115.38 read 117.45).
  bool refine = false;
  // Throws usage_error naming the field: start_bpm > 0, std_bpm > 0, ac_size_s > 0, finite.
  void validate() const;
};

// ref: librosa 0.10 feature.rhythm.tempo (aggregate=mean, prior=None). Returns the tempo in BPM,
// quantised to 60 sr / (hop k) unless options.refine. 0 when the envelope is empty.
double estimate_tempo(const std::vector<float>& onset_envelope, double sr_hz, int hop,
                      const TempoOptions& options = {});

// The tempo over time: one estimate every step_s, from the mean tempogram frame of the span_s
// around it (estimate_tempo's lag pick with its prior and refinement). Element b is the tempo at
// about (b + 0.5) step_s; 0 where the envelope is silent.
std::vector<double> local_tempo(const std::vector<float>& onset_envelope, double sr_hz, int hop,
                                const TempoOptions& options, double step_s = 1.0, double span_s = 12.0);

// The mean normalised autocorrelation of the envelope (estimate_tempo's tempogram) at the lag of
// `bpm` (linearly interpolated): how strongly the envelope repeats at that tempo, in [0, 1].
double tempo_strength(const std::vector<float>& onset_envelope, double sr_hz, int hop, double bpm,
                      const TempoOptions& options = {});

// ref: librosa 0.10 core.convert.time_to_frames: floor(floor(t * sr) / hop).
long long time_to_frames(double t_s, double sr_hz, int hop);

}  // namespace df::audio

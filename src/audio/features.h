// The music features the networks read (docs/DESIGN.md §3): 52-d framewise features (13 MFCC +
// delta + delta-delta + log energy + 12 chroma), a 53-d vector per beat (Hamming-weighted
// 0.8 s window + beat interval) and a 53-d vector per inter-beat segment (mean + duration).
//
// Layout of the 52 framewise values (and of the first 52 of every step vector):
//   [0, 13)  MFCC 0..12: 40 Slaney mel bands (n_fft 2048, hop 512, power 2), power_to_db
//            (ref 1, top_db 80 over the song), orthonormal DCT-II (librosa.feature.mfcc)
//   [13, 26) their delta, [26, 39) delta-delta (librosa.feature.delta: Savitzky-Golay width 9,
//            mode 'interp'; zeros when the song has fewer than 9 frames)
//   39       log frame energy: 10 log10(max(1e-10, sum_n (w[n] x[n])^2)) of the Hann-windowed frame
//   [40, 52) chroma_stft (power spectrum, tuning estimated by piptrack, infinity-normalised)
// Step vectors add, at index 52: the beat interval (per beat: to the next beat; the last beat
// repeats the previous interval) or the segment duration, in seconds.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "audio/audio.h"
#include "audio/beats.h"

namespace df::audio {

inline constexpr int kFrameFeatureDim = 52;
inline constexpr int kStepFeatureDim = 53;
inline constexpr int kMfccCount = 13;
inline constexpr int kMfccMels = 40;
inline constexpr int kChromaOffset = 40;
inline constexpr int kEnergyIndex = 39;
inline constexpr double kBeatWindowS = 0.8;  // the paper's per-beat window
using StepFeatures = std::array<float, kStepFeatureDim>;

struct MusicFeatures {
  double duration_s = 0;
  std::vector<double> beat_times_s;          // N beats
  std::vector<StepFeatures> per_beat;        // N vectors (stage 1 input)
  std::vector<StepFeatures> per_segment;     // N - 1 vectors (stage 2 input)
};

// Requires at least two beats inside the audio; throws df::input_error otherwise. Beats outside
// [0, duration] are dropped (with a warning).
MusicFeatures extract_features(const Audio& audio, const std::vector<double>& beat_times_s);

// The whole front end in one STFT analysis: beats (tracked, or `beats_s` when given: the
// --beats FILE override) and the per-beat / per-segment features. Throws df::input_error as
// track_beats and extract_features do.
struct AnalysisResult {
  BeatResult beats;
  MusicFeatures features;
};
AnalysisResult analyze_music(const Audio& audio, const BeatOptions& options = {},
                             const std::vector<double>* beats_s = nullptr);

// ---- Lower-level pieces ----

// Framewise features, frame t centred on sample t * 512 (time t * 512 / sr).
struct FrameFeatures {
  double frame_rate_hz = 0;            // sr / hop
  std::size_t frames = 0;
  double tuning = 0;                   // chroma tuning estimate (fractions of a semitone)
  std::vector<float> values;           // frames * kFrameFeatureDim, frame-major
  const float* frame(std::size_t t) const { return values.data() + t * kFrameFeatureDim; }
};

// One analysis of the song: the beat-tracking onset envelope (see beats.h) and / or the
// framewise features, sharing the STFT. Throws df::input_error for empty audio.
struct FrameAnalysis {
  std::vector<float> onset_envelope;   // empty unless want_onset
  FrameFeatures features;              // empty unless want_features
};
// source_bands_only: BeatOptions::source_bands_only. num_threads: workers over the frames (0: up
// to kMaxAnalysisThreads, at most the machine's cores, one per 256 frames); the result is the
// same for any number. max_kept_power_bytes: the chroma's pass reuses the first pass's power
// spectrogram when it is at most this large (64 MiB: about 6 minutes), else computes it again;
// the result is the same either way.
inline constexpr int kMaxAnalysisThreads = 4;
inline constexpr double kMaxKeptPowerBytes = 64.0 * 1024 * 1024;
FrameAnalysis analyze_frames(const Audio& audio, bool want_onset, bool want_features,
                             bool source_bands_only = true, int num_threads = 0,
                             double max_kept_power_bytes = kMaxKeptPowerBytes);

// The interval a per-beat vector holds at index kFrameFeatureDim: the time from beat i to the next
// one; the last beat repeats the interval before it; 0 for a single beat. Seconds; i must be
// below beat_times_s.size(). The trainer's key grids (train/trainer.cpp) compute theirs on a
// grid's beats with the same rule.
double beat_interval_s(const std::vector<double>& beat_times_s, std::size_t i);

// Per-beat and per-segment vectors from framewise features (beats already validated).
MusicFeatures features_from_frames(const FrameFeatures& frames, double duration_s,
                                   const std::vector<double>& beat_times_s);

// The per-segment vector of the segment from beat `first` to beat `last` (first < last) made of
// the segments [first, last) of `per_segment` (the vectors features_from_frames gives on
// `beat_times_s`): their frame means weighted by their durations, and the duration. That is
// features_from_frames's vector on a grid holding only those two beats, within one frame at each
// inner beat (where the beats' own frame ranges meet). The trainer's key grids use it for stage 2.
StepFeatures merged_segment(const std::vector<StepFeatures>& per_segment, const std::vector<double>& beat_times_s,
                            std::size_t first, std::size_t last);

// librosa.feature.delta(data, width=9, order, mode='interp') along a sequence with `stride`
// between consecutive elements (n elements). Writes n values to out (same stride).
void savgol_delta(const float* data, std::size_t n, std::size_t stride, int order, float* out);

}  // namespace df::audio

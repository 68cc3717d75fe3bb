// Tempo estimation and the Ellis (2007) dynamic-programming beat tracker, built on librosa
// 0.10.2's implementation (docs/DESIGN.md §3, ../shared/docs/SPECS.md §1.2-1.5) with three changes that are on by
// default (docs/AUDIO.md "Tracker changes" has the measurements behind each):
//   - latency: librosa's centred onset envelope puts the flux between STFT frames t-1 and t at
//     frame t + n_fft / (2 hop) = t + 2 although the frames are already centred, so its beats
//     come 46 ms late; we put it at frame t;
//   - the tempo is refined between autocorrelation lags and the DP uses the fractional frames
//     per beat (librosa rounds both to whole frames: 170 BPM reads 172.27);
//   - tightness 400 (Ellis' MATLAB default) instead of librosa's 100.
// BeatOptions::librosa() gives librosa 0.10.2's beat_track settings (tightness 100, whole
// frames, no compensation).
//
//   df::audio::BeatResult b = df::audio::track_beats(df::audio::load_audio("song.ogg"));
//   // b.tempo_bpm (e.g. 170.7), b.beat_times_s (seconds, strictly increasing)
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include "audio/audio.h"

namespace df::audio {

struct BeatOptions {
  std::optional<double> bpm;  // override the tempo estimate (the DP still places the beats)
  double start_bpm = 120.0;   // centre of the tempo prior (librosa start_bpm)
  double tightness = 400.0;   // DP transition weight (librosa: 100; Ellis' beat2.m: 400)
  bool trim = true;           // drop weak leading / trailing beats (librosa trim)
  bool fractional_tempo = true;     // refined tempo, fractional frames per beat (librosa: false)
  bool compensate_latency = true;   // onset flux at its own frame (librosa: false, +2 frames)
  // Onset median over the mel bands below the song's own Nyquist frequency only (librosa: all
  // 128 bands; an 8 kHz song then tracks at half its tempo: onset.h OnsetOptions::bands_used).
  bool source_bands_only = true;
  // Follow a tempo that changes (docs/AUDIO.md "Tempo changes"): sections of at least
  // min_section_s whose tempo differs from the rest by more than 8 % (and not by a metrical
  // ratio: 2, 3/2, ...) get their own beat period. librosa: one tempo for the whole file.
  bool follow_tempo_changes = true;
  double min_section_s = 16.0;
  // Throws usage_error naming the field: bpm in (0, 1000] when set, start_bpm in (0, 1000],
  // tightness >= 0, min_section_s > 0.
  void validate() const;
  // librosa 0.10.2 beat_track(y) defaults: tightness 100, whole-frame tempo, no compensation.
  static BeatOptions librosa() {
    BeatOptions o;
    o.tightness = 100.0;
    o.fractional_tempo = false;
    o.compensate_latency = false;
    o.source_bands_only = false;
    o.follow_tempo_changes = false;
    return o;
  }
};

// A stretch of the song at one tempo, from start_s to the next section's start.
struct TempoSection {
  double start_s = 0;
  double bpm = 0;
};

struct BeatResult {
  double tempo_bpm = 0;                // the whole file's (the first section's when it changes)
  std::vector<double> beat_times_s;    // strictly increasing
  std::vector<TempoSection> sections;  // two or more when the tempo changes; else empty
};

// Throws df::input_error naming audio.source when no beat can be found (silence, or under 1 s
// of audio without options.bpm).
// With options.bpm and an onset envelope that is all zeros (silence), returns a grid at that
// tempo from 0 s instead. Throws df::usage_error for a bpm outside (0, 1000].
BeatResult track_beats(const Audio& audio, const BeatOptions& options = {});

// Reads beat times (seconds, the first number on each line; '#' comments and blank lines
// ignored). Throws df::input_error for a missing file, a bad number, or non-increasing times.
std::vector<double> read_beat_file(const std::filesystem::path& path);

// ---- Lower-level pieces (librosa-compatible; exposed for tests and tools) ----

// The onset strength envelope beat_track uses: 128-band Slaney mel power spectrogram
// (n_fft 2048, hop 512, fmax sr/2), power_to_db (top_db 80), spectral flux with lag 1,
// median over bands, centred. One value per STFT frame.
std::vector<float> beat_onset_envelope(const Audio& audio, bool source_bands_only = true);

// ref: librosa 0.10.2 beat.__beat_tracker: beat frames from an onset envelope at the given
// tempo. Returns no beats (rather than failing) for the degenerate cases of ../shared/docs/SPECS.md §8: an
// all-zero envelope, fewer than 2 frames, no local maximum of the cumulative score, or no frame
// above the trim threshold.
// fractional_period: use frame_rate * 60 / bpm unrounded as the period in the local-score
// kernel and the transition cost (librosa rounds it to whole frames).
std::vector<long long> beat_track_frames(const std::vector<float>& onset_envelope,
                                         double frame_rate_hz, double bpm,
                                         double tightness = 100.0, bool trim = true,
                                         bool fractional_period = false);

// The DP with a tempo per section (sections sorted by start; the first starts at 0).
std::vector<long long> beat_track_frames_sections(const std::vector<float>& onset_envelope, double frame_rate_hz,
                                                  const std::vector<TempoSection>& sections,
                                                  double tightness = 400.0, bool trim = true);

// The sections of a song whose tempo changes (BeatOptions::follow_tempo_changes), found with
// local_tempo (onset.h); one section at `global_bpm` when it does not change.
std::vector<TempoSection> tempo_sections(const std::vector<float>& onset_envelope, double sr_hz, int hop,
                                         double global_bpm, const BeatOptions& options = {});

// track_beats from an onset envelope already computed from `audio` by beat_onset_envelope /
// analyze_frames (librosa's centred envelope; the latency compensation is applied here). Same
// errors as track_beats.
BeatResult beats_from_onset(const Audio& audio, const std::vector<float>& onset_envelope,
                            const BeatOptions& options = {});

// librosa.beat.beat_track(onset_envelope=..., sr, hop_length, start_bpm, tightness, trim, bpm)
// with units='time' (exactly so with BeatOptions::librosa(); options.fractional_tempo refines
// the tempo and the period; compensate_latency is not used here: the envelope is taken as
// given): tempo 0 and no beats for an all-zero envelope.
BeatResult beat_track_onset(const std::vector<float>& onset_envelope, double sr_hz, int hop,
                            const BeatOptions& options = {});

}  // namespace df::audio

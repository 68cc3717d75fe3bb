#include "audio/features.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>

#include "audio/beats.h"
#include "audio/chroma.h"
#include "audio/mel.h"
#include "audio/onset.h"
#include "audio/stft.h"
#include "base/arena.h"
#include "base/error.h"
#include "base/log.h"
#include "base/parallel.h"
#include "base/progress.h"

namespace df::audio {

namespace {
constexpr int kOnsetMels = 128;

// The onset bands that can hold content: those whose centre lies below the source's Nyquist
// frequency (all of them when the song's own rate is at least the analysis rate).
int bands_with_content(double sr, double source_rate_hz) {
  if (!(source_rate_hz > 0) || source_rate_hz >= sr) return kOnsetMels;
  // ref: librosa filters.mel: band b spans mel_frequencies(n_mels + 2)[b .. b + 2]
  const std::vector<double> edges = mel_frequencies(kOnsetMels + 2, 0.0, sr / 2.0);
  int n = 0;
  while (n < kOnsetMels && edges[static_cast<std::size_t>(n) + 1] < 0.5 * source_rate_hz) ++n;
  return std::max(n, 1);
}
}  // namespace

void savgol_delta(const float* x, std::size_t n, std::size_t stride, int order, float* out) {
  // ref: librosa 0.10 feature.delta = scipy.signal.savgol_filter(width 9, polyorder = deriv =
  //   order, mode='interp'). Interior taps (k = -4..4): order 1: k / 60; order 2:
  //   (3k^2 - 20) / 462 (../shared/docs/SPECS.md §2.4). 'interp' edges fit a polynomial of degree `order` to
  //   the first / last 9 samples; its order-th derivative is constant, i.e. equal to the interior
  //   value at index 4 / n - 5.
  if (n < 9) {
    for (std::size_t i = 0; i < n; ++i) out[i * stride] = 0.0f;
    return;
  }
  double c[9];
  for (int k = -4; k <= 4; ++k) c[k + 4] = order == 1 ? k / 60.0 : (3.0 * k * k - 20.0) / 462.0;
  for (std::size_t i = 4; i + 4 < n; ++i) {
    double acc = 0;
    for (int k = -4; k <= 4; ++k) acc += c[k + 4] * x[(i + k) * stride];
    out[i * stride] = static_cast<float>(acc);
  }
  for (std::size_t i = 0; i < 4; ++i) {
    out[i * stride] = out[4 * stride];
    out[(n - 1 - i) * stride] = out[(n - 5) * stride];
  }
}

namespace {

// Frames per worker below which a thread costs more than it saves (a 30 s song has 1 292).
constexpr std::size_t kMinFramesPerWorker = 256;

int analysis_workers(std::size_t frames, int num_threads) {
  const int want = num_threads > 0 ? num_threads : hardware_workers(kMaxAnalysisThreads);
  return static_cast<int>(std::clamp<std::size_t>(frames / kMinFramesPerWorker, 1, static_cast<std::size_t>(want)));
}

// Worker 0 reports the analysis' progress (done: frames over all workers); the others only stop
// when an interrupt arrived (base/progress.h), so that an interrupted long song stops at once.
void progress(int worker, double done, double total) {
  if (worker == 0)
    report_progress("analysis", done, total);
  else
    check_interrupt();
}

// MFCC, log energy and the MFCC deltas into ff.values, from the mel spectrogram (`mel_power`,
// power, frames x kMfccMels; turned into dB in place) and the frames' energies.
void mfcc_energy_deltas(std::vector<float>& mel_power, const std::vector<float>& energy, std::size_t frames,
                        FrameFeatures& ff) {
  // MFCC: ref: librosa 0.10 feature.mfcc: power_to_db(mel, top_db=80) then scipy dct type 2,
  //   norm 'ortho': c_k = s_k sum_n x_n cos(pi k (2n+1) / (2N)), s_0 = sqrt(1/N), s_k = sqrt(2/N)
  power_to_db_inplace(mel_power.data(), mel_power.size());
  clamp_top_db(mel_power.data(), mel_power.size(), 80.0);
  std::vector<float> dct(static_cast<std::size_t>(kMfccCount) * kMfccMels);
  for (int k = 0; k < kMfccCount; ++k) {
    const double s = k == 0 ? std::sqrt(1.0 / kMfccMels) : std::sqrt(2.0 / kMfccMels);
    for (int m = 0; m < kMfccMels; ++m) {
      dct[k * kMfccMels + m] = static_cast<float>(s * std::cos(std::numbers::pi * k * (2 * m + 1) / (2.0 * kMfccMels)));
    }
  }
  for (std::size_t t = 0; t < frames; ++t) {
    const float* mdb = mel_power.data() + t * kMfccMels;
    float* f = ff.values.data() + t * kFrameFeatureDim;
    for (int k = 0; k < kMfccCount; ++k) {
      float acc = 0;
      for (int m = 0; m < kMfccMels; ++m) acc += dct[k * kMfccMels + m] * mdb[m];
      f[k] = acc;
    }
    // docs/DESIGN.md §3 log frame energy (dB of the windowed frame's energy)
    f[kEnergyIndex] = 10.0f * std::log10(std::max(1e-10f, energy[t]));
  }
  for (int k = 0; k < kMfccCount; ++k) {
    savgol_delta(ff.values.data() + k, frames, kFrameFeatureDim, 1, ff.values.data() + kMfccCount + k);
    savgol_delta(ff.values.data() + k, frames, kFrameFeatureDim, 2, ff.values.data() + 2 * kMfccCount + k);
  }
}

}  // namespace

FrameAnalysis analyze_frames(const Audio& audio, bool want_onset, bool want_features, bool source_bands_only,
                             int num_threads, double max_kept_power_bytes) {
  if (audio.samples.empty() || !(audio.sample_rate_hz > 0)) {
    throw input_error(audio.source, ": no audio samples to analyse");
  }
  const double sr = audio.sample_rate_hz;
  const float* x = audio.samples.data();
  const std::size_t n = audio.samples.size();
  const Stft shape(kNfft, kHop, true);
  const int bins = shape.bins();
  const std::size_t frames = shape.frames(n);
  FrameAnalysis out;

  // Filterbanks, built once per analysis.
  const Filterbank mel_onset = mel_filterbank(sr, kNfft, kOnsetMels, 0.0, sr / 2.0);  // ref: onset.py fmax = sr/2
  const Filterbank mel_mfcc = mel_filterbank(sr, kNfft, kMfccMels);
  std::vector<float> onset_db, mfcc_db, energy;
  if (want_onset) onset_db.resize(frames * kOnsetMels);
  if (want_features) {
    mfcc_db.resize(frames * kMfccMels);
    energy.resize(frames);
  }
  // Every frame is independent of the others up to here: the frames are cut into one contiguous
  // range per worker, each with its own STFT buffers and tuning peaks (appended in frame order,
  // so the result is the same for any number of workers); worker 0 is this thread and reports.
  const int workers = analysis_workers(frames, num_threads);
  std::vector<TuningEstimator> tuning(static_cast<std::size_t>(workers), TuningEstimator(sr, kNfft, 12));
  const double total = static_cast<double>(frames) * (want_features ? 2 : 1);
  // The chroma needs the tuning of the whole song, so its pass comes second. A song whose power
  // spectrogram fits in max_kept_power_bytes (about 6 minutes) keeps it from pass 1, in huge pages
  // (its 4 KiB pages' faults would cost what the second STFT saves); a longer one computes it
  // again (the 1-hour song's peak memory, docs/PERFORMANCE.md). The same values either way.
  const bool keep_power = want_features && static_cast<double>(frames) * bins * sizeof(float) <= max_kept_power_bytes;
  FloatArena kept_arena(keep_power ? frames * static_cast<std::size_t>(bins) : 0);
  const std::span<float> kept =
      keep_power ? kept_arena.take(frames * static_cast<std::size_t>(bins)) : std::span<float>();
  // Both passes: every worker's frames in blocks of Filterbank::kBlock, each block's power spectra
  // (pass 1 computes them, into `kept` when kept; pass 2 reads those or computes them again) and
  // the block interleaved for the filterbanks; fn(w, t0, m, power, block), power m rows of bins.
  // `done` frames of the whole analysis precede the pass (progress).
  constexpr int B = Filterbank::kBlock;
  auto blocks = [&](bool first_pass, double done, const auto& fn) {
    in_parallel(frames, workers, [&](std::size_t begin, std::size_t end, int w) {
      Stft st(kNfft, kHop, true);
      std::vector<float> rows(keep_power ? 0 : static_cast<std::size_t>(B) * bins);
      Filterbank::SpectraBlock block;
      for (std::size_t t0 = begin; t0 < end; t0 += B) {
        const int m = static_cast<int>(std::min<std::size_t>(B, end - t0));
        if ((t0 - begin) % 4096 == 0) progress(w, done + static_cast<double>(t0 - begin) * workers, total);
        float* power = keep_power ? kept.data() + t0 * static_cast<std::size_t>(bins) : rows.data();
        if (first_pass || !keep_power)
          for (int k = 0; k < m; ++k) st.power(x, n, t0 + k, power + static_cast<std::size_t>(k) * bins);
        block.fill(power, m, bins, static_cast<std::size_t>(bins));
        fn(w, t0, m, static_cast<const float*>(power), block);
      }
    });
  };
  // Pass 1: mel spectrograms, energy, piptrack peaks.
  blocks(true, 0.0, [&](int w, std::size_t t0, int m, const float* power, const Filterbank::SpectraBlock& block) {
    if (want_onset) mel_onset.apply_block(block, onset_db.data() + t0 * kOnsetMels);
    if (!want_features) return;
    mel_mfcc.apply_block(block, mfcc_db.data() + t0 * kMfccMels);
    for (int k = 0; k < m; ++k) {
      const float* p = power + static_cast<std::size_t>(k) * bins;
      // Parseval: sum_n (w x)^2 = (P[0] + P[N/2] + 2 sum_{0<k<N/2} P[k]) / N
      double e = p[0] + p[bins - 1];
      for (int b = 1; b < bins - 1; ++b) e += 2.0 * p[b];
      energy[t0 + k] = static_cast<float>(e / kNfft);
      tuning[static_cast<std::size_t>(w)].add_frame(p);
    }
  });
  for (int w = 1; w < workers; ++w) tuning[0].append(tuning[static_cast<std::size_t>(w)]);

  if (want_onset) {
    // ref: librosa 0.10 onset_strength_multi: power_to_db(melspectrogram) then flux, median
    power_to_db_inplace(onset_db.data(), onset_db.size());
    clamp_top_db(onset_db.data(), onset_db.size(), 80.0);
    OnsetOptions o;
    o.aggregate = Aggregate::kMedian;  // ref: beat_track uses aggregate=np.median
    o.bands_used = source_bands_only ? bands_with_content(sr, audio.source_rate_hz) : kOnsetMels;
    out.onset_envelope = onset_strength_from_db(onset_db.data(), frames, kOnsetMels, o);
    std::vector<float>().swap(onset_db);
  }
  if (!want_features) {
    report_progress("analysis", 1, 1);
    return out;
  }

  FrameFeatures& ff = out.features;
  ff.frame_rate_hz = sr / kHop;
  ff.frames = frames;
  ff.values.assign(frames * kFrameFeatureDim, 0.0f);

  mfcc_energy_deltas(mfcc_db, energy, frames, ff);
  std::vector<float>().swap(mfcc_db);

  // Pass 2: chroma_stft with the estimated tuning.
  // ref: librosa 0.10 feature.chroma_stft(norm=inf, tuning=estimate_tuning(S=power))
  ff.tuning = tuning[0].estimate();
  const Filterbank chroma_fb = chroma_filterbank(sr, kNfft, 12, ff.tuning);
  blocks(false, static_cast<double>(frames),
         [&](int, std::size_t t0, int m, const float*, const Filterbank::SpectraBlock& block) {
           float chroma[B * 12];
           chroma_fb.apply_block(block, chroma);
           for (int k = 0; k < m; ++k) {
             const float* c = chroma + k * 12;
             float mx = 0;
             for (int i = 0; i < 12; ++i) mx = std::max(mx, std::abs(c[i]));
             // ref: util.normalize(norm=inf): frames whose max is below tiny are left as they are
             const float scale = mx < std::numeric_limits<float>::min() ? 1.0f : 1.0f / mx;
             float* f = ff.values.data() + (t0 + k) * kFrameFeatureDim + kChromaOffset;
             for (int i = 0; i < 12; ++i) f[i] = c[i] * scale;
           }
         });
  report_progress("analysis", 1, 1);
  return out;
}

double beat_interval_s(const std::vector<double>& beat_times_s, std::size_t i) {
  const std::size_t n = beat_times_s.size();
  if (i >= n) throw internal_error("beat_interval_s: beat ", i, " of ", n);
  if (i + 1 < n) return beat_times_s[i + 1] - beat_times_s[i];
  return n > 1 ? beat_times_s[i] - beat_times_s[i - 1] : 0.0;
}

StepFeatures merged_segment(const std::vector<StepFeatures>& per_segment, const std::vector<double>& beats,
                            std::size_t first, std::size_t last) {
  if (!(first < last) || last >= beats.size() || last > per_segment.size())
    throw internal_error("merged_segment: segments [", first, ", ", last, ") of ", per_segment.size(), " (",
                         beats.size(), " beats)");
  double acc[kFrameFeatureDim] = {}, duration = 0;
  for (std::size_t b = first; b < last; ++b) {
    const double d = beats[b + 1] - beats[b];
    for (int c = 0; c < kFrameFeatureDim; ++c) acc[c] += d * per_segment[b][static_cast<std::size_t>(c)];
    duration += d;
  }
  StepFeatures f{};
  for (int c = 0; c < kFrameFeatureDim; ++c)
    f[static_cast<std::size_t>(c)] =
        static_cast<float>(duration > 0 ? acc[c] / duration : per_segment[first][static_cast<std::size_t>(c)]);
  f[kFrameFeatureDim] = static_cast<float>(beats[last] - beats[first]);
  return f;
}

MusicFeatures features_from_frames(const FrameFeatures& ff, double duration_s, const std::vector<double>& beats) {
  MusicFeatures mf;
  mf.duration_s = duration_s;
  mf.beat_times_s = beats;
  const std::size_t nb = beats.size();
  if (ff.frames == 0) return mf;
  const double fr = ff.frame_rate_hz;
  const long long last_frame = static_cast<long long>(ff.frames) - 1;
  auto nearest_frame = [&](double t) { return std::clamp<long long>(std::llround(t * fr), 0, last_frame); };
  mf.per_beat.resize(nb);
  const double half = kBeatWindowS / 2.0;
  for (std::size_t i = 0; i < nb; ++i) {
    // docs/DESIGN.md §3: Hamming-weighted mean over the 0.8 s window centred on the beat; frame f
    // (time f / fr) has weight 0.54 + 0.46 cos(2 pi (t_f - t_b) / 0.8) for |t_f - t_b| <= 0.4 s
    // (the Hamming window over the window's span); frames outside the audio do not count.
    const double tb = beats[i];
    const long long f0 = std::max<long long>(0, static_cast<long long>(std::ceil((tb - half) * fr - 1e-9)));
    const long long f1 = std::min<long long>(last_frame, static_cast<long long>(std::floor((tb + half) * fr + 1e-9)));
    double acc[kFrameFeatureDim] = {};
    double wsum = 0;
    for (long long f = f0; f <= f1; ++f) {
      const double dt = f / fr - tb;
      if (std::abs(dt) > half + 1e-9) continue;
      const double w = 0.54 + 0.46 * std::cos(2.0 * std::numbers::pi * dt / kBeatWindowS);
      const float* v = ff.frame(static_cast<std::size_t>(f));
      for (int d = 0; d < kFrameFeatureDim; ++d) acc[d] += w * v[d];
      wsum += w;
    }
    StepFeatures& s = mf.per_beat[i];
    if (wsum > 0) {
      for (int d = 0; d < kFrameFeatureDim; ++d) s[d] = static_cast<float>(acc[d] / wsum);
    } else {
      const float* v = ff.frame(static_cast<std::size_t>(nearest_frame(tb)));
      std::copy(v, v + kFrameFeatureDim, s.begin());
    }
    s[kFrameFeatureDim] = static_cast<float>(beat_interval_s(beats, i));
  }
  if (nb >= 2) mf.per_segment.resize(nb - 1);
  for (std::size_t i = 0; i + 1 < nb; ++i) {
    // docs/DESIGN.md §3: the mean of the framewise features over [t_i, t_{i+1}) + the duration.
    const double a = beats[i], b = beats[i + 1];
    const long long f0 = std::max<long long>(0, static_cast<long long>(std::ceil(a * fr - 1e-9)));
    const long long f1 = std::min<long long>(last_frame, static_cast<long long>(std::ceil(b * fr - 1e-9)) - 1);
    StepFeatures& s = mf.per_segment[i];
    if (f1 >= f0) {
      double acc[kFrameFeatureDim] = {};
      for (long long f = f0; f <= f1; ++f) {
        const float* v = ff.frame(static_cast<std::size_t>(f));
        for (int d = 0; d < kFrameFeatureDim; ++d) acc[d] += v[d];
      }
      const double cnt = static_cast<double>(f1 - f0 + 1);
      for (int d = 0; d < kFrameFeatureDim; ++d) s[d] = static_cast<float>(acc[d] / cnt);
    } else {
      // a segment shorter than one hop: the frame nearest its middle
      const float* v = ff.frame(static_cast<std::size_t>(nearest_frame(0.5 * (a + b))));
      std::copy(v, v + kFrameFeatureDim, s.begin());
    }
    s[kFrameFeatureDim] = static_cast<float>(b - a);
  }
  return mf;
}

namespace {
std::vector<double> beats_inside(const Audio& audio, const std::vector<double>& beats, double duration) {
  std::vector<double> in;
  in.reserve(beats.size());
  std::size_t dropped = 0;
  for (std::size_t i = 0; i < beats.size(); ++i) {
    const double t = beats[i];
    if (!std::isfinite(t)) throw input_error(audio.source, ": beat ", i, " is not a finite time");
    if (!in.empty() && t <= in.back()) throw input_error(audio.source, ": beat times must be strictly increasing");
    if (t < 0 || t > duration) {
      ++dropped;
      continue;
    }
    in.push_back(t);
  }
  if (dropped) log_warn(audio.source, ": ", dropped, " beat(s) outside the audio (0-", duration, " s) were dropped");
  if (in.size() < 2) {
    throw input_error(audio.source, ": need at least two beats inside the audio for features, got ", in.size());
  }
  return in;
}
}  // namespace

MusicFeatures extract_features(const Audio& audio, const std::vector<double>& beat_times_s) {
  const double duration =
      audio.sample_rate_hz > 0 ? static_cast<double>(audio.samples.size()) / audio.sample_rate_hz : 0.0;
  const std::vector<double> beats = beats_inside(audio, beat_times_s, duration);
  const FrameAnalysis fa = analyze_frames(audio, false, true);
  return features_from_frames(fa.features, audio.duration_s > 0 ? audio.duration_s : duration, beats);
}

AnalysisResult analyze_music(const Audio& audio, const BeatOptions& options, const std::vector<double>* given) {
  AnalysisResult r;
  const double duration =
      audio.sample_rate_hz > 0 ? static_cast<double>(audio.samples.size()) / audio.sample_rate_hz : 0.0;
  std::vector<double> beats;
  if (given) beats = beats_inside(audio, *given, duration);  // fail before the analysis
  const FrameAnalysis fa = analyze_frames(audio, given == nullptr, true, options.source_bands_only);
  if (given) {
    r.beats.beat_times_s = beats;
    if (beats.size() >= 2) r.beats.tempo_bpm = 60.0 * (beats.size() - 1) / (beats.back() - beats.front());
  } else {
    r.beats = beats_from_onset(audio, fa.onset_envelope, options);
    beats = beats_inside(audio, r.beats.beat_times_s, duration);
  }
  r.features = features_from_frames(fa.features, audio.duration_s > 0 ? audio.duration_s : duration, beats);
  return r;
}

std::vector<float> beat_onset_envelope(const Audio& audio, bool source_bands_only) {
  return analyze_frames(audio, true, false, source_bands_only).onset_envelope;
}

}  // namespace df::audio

#include "audio/beats.h"

#include <algorithm>
#include <cfenv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "audio/onset.h"
#include "audio/stft.h"
#include "base/error.h"

namespace df::audio {

namespace {

constexpr double kMinTrackedDurationS = 1.0;

// NumPy rounding: half to even (FE_TONEAREST is the default rounding mode).
double round_half_even(double x) { return std::nearbyint(x); }

// ref: librosa util.localmax along the last axis: x[n] > x[n-1] and x[n] >= x[n+1]; the first
// element is never a maximum, the last is one iff x[N-1] > x[N-2].
std::vector<char> localmax(const std::vector<double>& x) {
  const std::size_t n = x.size();
  std::vector<char> m(n, 0);
  for (std::size_t i = 1; i < n; ++i) {
    const bool right = i + 1 < n ? x[i] >= x[i + 1] : true;
    m[i] = x[i] > x[i - 1] && right;
  }
  return m;
}

double median(std::vector<double> v) {
  const std::size_t n = v.size(), mid = n / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  if (n % 2 == 1) return v[mid];
  const double lower = *std::max_element(v.begin(), v.begin() + mid);
  return 0.5 * (lower + v[mid]);
}

}  // namespace

std::vector<long long> beat_track_frames(const std::vector<float>& onset, double frame_rate,
                                         double bpm, double tightness, bool trim, bool fractional) {
  const std::size_t n = onset.size();
  if (n < 2 || !(bpm > 0) || !(tightness > 0)) return {};
  if (std::none_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; })) return {};

  // ref: librosa 0.10.2 __beat_tracker: frames_per_beat = np.round(frame_rate * 60 / bpm)
  //   (fractional: unrounded, not below 1)
  const double fpb = std::max(1.0, fractional ? frame_rate * 60.0 / bpm : round_half_even(frame_rate * 60.0 / bpm));

  // ref: __normalize_onsets: onsets / (std(ddof=1) + tiny(float32))
  double mean = 0;
  for (float v : onset) mean += v;
  mean /= static_cast<double>(n);
  double var = 0;
  for (float v : onset) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / static_cast<double>(n - 1));
  const double norm = sd + std::numeric_limits<float>::min();
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = onset[i] / norm;

  // ref: __beat_local_score (static tempo): window = exp(-0.5 (arange(-P, P+1) * 32 / P)^2);
  //   localscore[i] = sum_{k = max(0, i+K//2-N+1)}^{min(i+K//2, K) - 1} window[k] x[i+K//2-k]
  //   (0.10.2's loop bound, which leaves x[0] out of every sum; harmless since x[0] is padding).
  const long long P = static_cast<long long>(round_half_even(fpb));  // kernel half-width
  const long long K = 2 * P + 1;
  std::vector<double> window(K);
  for (long long k = 0; k < K; ++k) {
    const double z = static_cast<double>(k - P) * 32.0 / fpb;
    window[k] = std::exp(-0.5 * z * z);
  }
  const long long N = static_cast<long long>(n);
  std::vector<double> localscore(n, 0.0);
  for (long long i = 0; i < N; ++i) {
    double acc = 0;
    const long long k0 = std::max<long long>(0, i + K / 2 - N + 1);
    const long long k1 = std::min<long long>(i + K / 2, K);
    for (long long k = k0; k < k1; ++k) acc += window[k] * x[i + K / 2 - k];
    localscore[i] = acc;
  }

  // ref: __beat_track_dp (0.10.2): predecessors loc from i - round(P/2) down to i - 2P
  //   (fractional P: i - round(2P)),
  //   score = cumscore[loc] - tightness (ln(i - loc) - ln P)^2, strictly greater wins (nearest).
  const double score_thresh = 0.01 * *std::max_element(localscore.begin(), localscore.end());
  const float tight = static_cast<float>(tightness);  // numba signature takes float32
  std::vector<double> cumscore(n, 0.0);
  std::vector<long long> backlink(n, -1);
  const long long near_off = static_cast<long long>(round_half_even(fpb / 2.0));
  const long long far_off = static_cast<long long>(round_half_even(2.0 * fpb));
  const double log_p = std::log(fpb);
  // The transition cost only depends on i - loc: precompute it for d in [round(P/2), far].
  std::vector<double> txcost(far_off + 1, 0.0);
  for (long long d = std::max<long long>(near_off, 1); d <= far_off; ++d) {
    const double z = std::log(static_cast<double>(d)) - log_p;
    txcost[d] = tight * z * z;
  }
  bool first_beat = true;
  for (long long i = 0; i < N; ++i) {
    double best_score = -std::numeric_limits<double>::infinity();
    long long beat_location = -1;
    for (long long loc = i - near_off; loc > i - far_off - 1; --loc) {
      if (loc < 0) break;
      const long long d = i - loc;
      const double score = d >= 1 ? cumscore[loc] - txcost[d]
                                  : cumscore[loc] - tight * (std::log(0.0) - log_p) * (std::log(0.0) - log_p);
      if (score > best_score) {
        best_score = score;
        beat_location = loc;
      }
    }
    cumscore[i] = beat_location >= 0 ? localscore[i] + best_score : localscore[i];
    if (first_beat && localscore[i] < score_thresh) {
      backlink[i] = -1;
    } else {
      backlink[i] = beat_location;
      first_beat = false;
    }
  }

  // ref: __last_beat: threshold = 0.5 * median(cumscore at local maxima); the last local max
  //   with cumscore >= threshold.
  const std::vector<char> maxes = localmax(cumscore);
  std::vector<double> peak_scores;
  for (std::size_t i = 0; i < n; ++i) if (maxes[i]) peak_scores.push_back(cumscore[i]);
  if (peak_scores.empty()) return {};  // guard: no local maximum (librosa: masked median)
  const double threshold_last = 0.5 * median(peak_scores);
  long long tail = -1;
  for (long long i = N - 1; i >= 0; --i) {
    if (maxes[i] && cumscore[i] >= threshold_last) {
      tail = i;
      break;
    }
  }
  if (tail < 0) return {};

  // ref: __dp_backtrack into a boolean mask
  std::vector<char> beats(n, 0);
  for (long long b = tail; b >= 0; b = backlink[b]) beats[b] = 1;

  // ref: __trim_beats (0.10.2): smooth_boe = np.convolve(localscore[beats], hanning(5))
  //   [2 : len(localscore) + 2]; threshold = 0.5 * sqrt(mean(smooth_boe^2)) (0 if not trim);
  //   clear frames from the start while localscore <= threshold, and likewise from the end.
  double threshold = 0.0;
  if (trim) {
    std::vector<double> sel;
    for (std::size_t i = 0; i < n; ++i) if (beats[i]) sel.push_back(localscore[i]);
    const double w[5] = {0.0, 0.5, 1.0, 0.5, 0.0};  // ref: np.hanning(5)
    const long long nb = static_cast<long long>(sel.size());
    const long long full = nb + 4;
    const long long lo = 2, hi = std::min<long long>(N + 2, full);
    double acc = 0;
    long long count = 0;
    for (long long j = lo; j < hi; ++j) {
      double c = 0;
      for (int k = 0; k < 5; ++k) {
        const long long src = j - k;
        if (src >= 0 && src < nb) c += sel[src] * w[k];
      }
      acc += c * c;
      ++count;
    }
    threshold = count > 0 ? 0.5 * std::sqrt(acc / static_cast<double>(count)) : 0.0;
  }
  long long a = 0;
  while (a < N && localscore[a] <= threshold) beats[a++] = 0;  // guard: bounds (SPECS §8)
  long long b = N - 1;
  while (b >= 0 && localscore[b] <= threshold) beats[b--] = 0;

  std::vector<long long> out;
  for (long long i = 0; i < N; ++i) if (beats[i]) out.push_back(i);
  return out;
}

BeatResult beat_track_onset(const std::vector<float>& onset, double sr, int hop, const BeatOptions& o) {
  BeatResult r;
  if (std::none_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; })) return r;
  double bpm;
  if (o.bpm) {
    bpm = *o.bpm;
  } else {
    TempoOptions t;
    t.start_bpm = o.start_bpm;
    t.refine = o.fractional_tempo;
    bpm = estimate_tempo(onset, sr, hop, t);
  }
  r.tempo_bpm = bpm;
  if (!(bpm > 0)) return r;
  const std::vector<long long> frames =
      beat_track_frames(onset, sr / hop, bpm, o.tightness, o.trim, o.fractional_tempo);
  r.beat_times_s.reserve(frames.size());
  // ref: librosa frames_to_time: frames * hop / sr
  for (long long f : frames) r.beat_times_s.push_back(static_cast<double>(f) * hop / sr);
  return r;
}

BeatResult track_beats(const Audio& audio, const BeatOptions& options) {
  if (options.bpm && !(*options.bpm > 0 && *options.bpm <= 1000)) {
    throw usage_error("--bpm must be in (0, 1000], got ", *options.bpm);
  }
  if (audio.samples.empty() || !(audio.sample_rate_hz > 0)) {
    throw input_error(audio.source, ": no audio samples to track beats in");
  }
  return beats_from_onset(audio, beat_onset_envelope(audio, options.source_bands_only), options);
}

BeatResult beats_from_onset(const Audio& audio, const std::vector<float>& onset, const BeatOptions& options) {
  if (options.bpm && !(*options.bpm > 0 && *options.bpm <= 1000)) {
    throw usage_error("--bpm must be in (0, 1000], got ", *options.bpm);
  }
  const bool silent = std::none_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; });
  const double duration = static_cast<double>(audio.samples.size()) / audio.sample_rate_hz;
  if (silent && options.bpm) {
    // DESIGN.md §3: with --bpm, silence gets a grid at that tempo.
    BeatResult r;
    r.tempo_bpm = *options.bpm;
    const double period = 60.0 / *options.bpm;
    for (long long k = 0; k * period < duration; ++k) r.beat_times_s.push_back(k * period);
    return r;
  }
  if (!options.bpm && duration < kMinTrackedDurationS) {
    // The tempo comes from an 8 s autocorrelation window: below a second there is nothing to
    // estimate (0.3 s of music "tracks" as one beat at 287 BPM).
    throw input_error(audio.source, ": ", duration, " s of audio is too short to track beats (at least ",
                      kMinTrackedDurationS, " s; pass --bpm to place beats at a given tempo)");
  }
  if (silent) {
    throw input_error(audio.source,
                      ": no beat found: the audio is silent or has no onsets (a steady sound); pass --bpm to get a grid");
  }
  BeatResult r;
  if (options.compensate_latency) {
    // librosa's centred envelope holds the flux between frames t-1 and t at index
    // t + n_fft / (2 hop): move it back to t (the last two frames' flux is lost either way:
    // librosa truncates the envelope to the frame count).
    const std::size_t shift = static_cast<std::size_t>(kNfft / (2 * kHop));
    std::vector<float> moved(onset.size(), 0.0f);
    for (std::size_t t = 0; t + shift < onset.size(); ++t) moved[t] = onset[t + shift];
    r = beat_track_onset(moved, audio.sample_rate_hz, kHop, options);
  } else {
    r = beat_track_onset(onset, audio.sample_rate_hz, kHop, options);
  }
  if (r.beat_times_s.empty()) {
    throw input_error(audio.source, ": no beat found (", duration < 2.0 ? "the audio is too short" : "no regular onsets",
                      ", ", duration, " s)");
  }
  return r;
}

std::vector<double> read_beat_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw input_error(path.string(), ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw input_error(path.string(), ": is a directory, not a beat file");
  std::ifstream in(path);
  if (!in) throw input_error(path.string(), ": cannot open");
  std::vector<double> t;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string tok;
    if (!(ls >> tok)) continue;
    // the first field (tab / space / comma separated)
    if (const auto comma = tok.find(','); comma != std::string::npos) tok.resize(comma);
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (tok.empty() || end != tok.c_str() + tok.size() || !std::isfinite(v)) {
      throw input_error(path.string(), ":", line_no, ": not a beat time in seconds: '", tok, "'");
    }
    if (v < 0) throw input_error(path.string(), ":", line_no, ": negative beat time ", v);
    if (!t.empty() && v <= t.back()) {
      throw input_error(path.string(), ":", line_no, ": beat times must be strictly increasing (", v,
                        " after ", t.back(), ")");
    }
    t.push_back(v);
  }
  if (in.bad()) throw input_error(path.string(), ": read error");
  return t;
}

}  // namespace df::audio

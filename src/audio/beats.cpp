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

namespace {

// The period-dependent parts of the tracker for one frames-per-beat value: the local-score
// kernel and the transition costs.
struct PeriodTables {
  double fpb = 0;
  long long P = 0, K = 0, near_off = 0, far_off = 0;
  double log_p = 0;
  std::vector<double> window, txcost;
  PeriodTables(double fpb_, float tight) : fpb(fpb_) {
    // ref: __beat_local_score (static tempo): window = exp(-0.5 (arange(-P, P+1) * 32 / P)^2)
    P = static_cast<long long>(round_half_even(fpb));  // kernel half-width
    K = 2 * P + 1;
    window.resize(static_cast<std::size_t>(K));
    for (long long k = 0; k < K; ++k) {
      const double z = static_cast<double>(k - P) * 32.0 / fpb;
      window[static_cast<std::size_t>(k)] = std::exp(-0.5 * z * z);
    }
    // ref: __beat_track_dp (0.10.2): predecessors from i - round(P/2) down to i - round(2P);
    // the transition cost only depends on i - loc: precomputed for d in [round(P/2), far].
    near_off = static_cast<long long>(round_half_even(fpb / 2.0));
    far_off = static_cast<long long>(round_half_even(2.0 * fpb));
    log_p = std::log(fpb);
    txcost.assign(static_cast<std::size_t>(far_off) + 1, 0.0);
    for (long long d = std::max<long long>(near_off, 1); d <= far_off; ++d) {
      const double z = std::log(static_cast<double>(d)) - log_p;
      txcost[static_cast<std::size_t>(d)] = tight * z * z;
    }
  }
};

// ref: __normalize_onsets: onsets / (std(ddof=1) + tiny(float32))
std::vector<double> normalized_onsets(const std::vector<float>& onset) {
  const std::size_t n = onset.size();
  double mean = 0;
  for (float v : onset) mean += v;
  mean /= static_cast<double>(n);
  double var = 0;
  for (float v : onset) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / static_cast<double>(n - 1));
  const double norm = sd + std::numeric_limits<float>::min();
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = onset[i] / norm;
  return x;
}

// ref: __beat_local_score: localscore[i] = sum_{k = max(0, i+K//2-N+1)}^{min(i+K//2, K) - 1}
//   window[k] x[i+K//2-k] (0.10.2's loop bound, which leaves x[0] out of every sum; harmless
//   since x[0] is padding), with frame i's own period's kernel.
std::vector<double> local_score(const std::vector<double>& x, const std::vector<PeriodTables>& tables,
                                const std::vector<int>& period) {
  const long long N = static_cast<long long>(x.size());
  std::vector<double> localscore(x.size(), 0.0);
  for (long long i = 0; i < N; ++i) {
    const PeriodTables& pt = tables[static_cast<std::size_t>(period[static_cast<std::size_t>(i)])];
    const long long K = pt.K;
    double acc = 0;
    const long long k0 = std::max<long long>(0, i + K / 2 - N + 1);
    const long long k1 = std::min<long long>(i + K / 2, K);
    for (long long k = k0; k < k1; ++k) acc += pt.window[static_cast<std::size_t>(k)] * x[static_cast<std::size_t>(i + K / 2 - k)];
    localscore[static_cast<std::size_t>(i)] = acc;
  }
  return localscore;
}

// The DP's cumulative score and each frame's best predecessor (-1: none).
struct DpResult {
  std::vector<double> cumscore;
  std::vector<long long> backlink;
};

// ref: __beat_track_dp (0.10.2): score = cumscore[loc] - tightness (ln(i - loc) - ln P)^2,
//   strictly greater wins (nearest), with frame i's own period's costs.
DpResult track_dp(const std::vector<double>& localscore, const std::vector<PeriodTables>& tables,
                  const std::vector<int>& period, float tight) {
  const std::size_t n = localscore.size();
  const long long N = static_cast<long long>(n);
  const double score_thresh = 0.01 * *std::max_element(localscore.begin(), localscore.end());
  DpResult r{std::vector<double>(n, 0.0), std::vector<long long>(n, -1)};
  std::vector<double>& cumscore = r.cumscore;
  bool first_beat = true;
  for (long long i = 0; i < N; ++i) {
    const PeriodTables& pt = tables[static_cast<std::size_t>(period[static_cast<std::size_t>(i)])];
    double best_score = -std::numeric_limits<double>::infinity();
    long long beat_location = -1;
    for (long long loc = i - pt.near_off; loc > i - pt.far_off - 1; --loc) {
      if (loc < 0) break;
      const long long d = i - loc;
      const double score = d >= 1 ? cumscore[static_cast<std::size_t>(loc)] - pt.txcost[static_cast<std::size_t>(d)]
                                  : cumscore[static_cast<std::size_t>(loc)] -
                                        tight * (std::log(0.0) - pt.log_p) * (std::log(0.0) - pt.log_p);
      if (score > best_score) {
        best_score = score;
        beat_location = loc;
      }
    }
    const std::size_t u = static_cast<std::size_t>(i);
    cumscore[u] = beat_location >= 0 ? localscore[u] + best_score : localscore[u];
    if (first_beat && localscore[u] < score_thresh) {
      r.backlink[u] = -1;
    } else {
      r.backlink[u] = beat_location;
      first_beat = false;
    }
  }
  return r;
}

// ref: __last_beat: threshold = 0.5 * median(cumscore at local maxima); the last local max
//   with cumscore >= threshold. -1: none.
long long last_beat(const std::vector<double>& cumscore) {
  const std::vector<char> maxes = localmax(cumscore);
  std::vector<double> peak_scores;
  for (std::size_t i = 0; i < cumscore.size(); ++i) if (maxes[i]) peak_scores.push_back(cumscore[i]);
  if (peak_scores.empty()) return -1;  // guard: no local maximum (librosa: masked median)
  const double threshold_last = 0.5 * median(peak_scores);
  for (long long i = static_cast<long long>(cumscore.size()) - 1; i >= 0; --i)
    if (maxes[static_cast<std::size_t>(i)] && cumscore[static_cast<std::size_t>(i)] >= threshold_last) return i;
  return -1;
}

// ref: __trim_beats (0.10.2): smooth_boe = np.convolve(localscore[beats], hanning(5))
//   [2 : len(localscore) + 2]; threshold = 0.5 * sqrt(mean(smooth_boe^2)) (0 if not trim);
//   clear frames from the start while localscore <= threshold, and likewise from the end.
void trim_beats(const std::vector<double>& localscore, bool trim, std::vector<char>& beats) {
  const std::size_t n = localscore.size();
  const long long N = static_cast<long long>(n);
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
        if (src >= 0 && src < nb) c += sel[static_cast<std::size_t>(src)] * w[k];
      }
      acc += c * c;
      ++count;
    }
    threshold = count > 0 ? 0.5 * std::sqrt(acc / static_cast<double>(count)) : 0.0;
  }
  long long a = 0;
  while (a < N && localscore[static_cast<std::size_t>(a)] <= threshold) beats[static_cast<std::size_t>(a++)] = 0;  // guard: bounds (SPECS §8)
  long long b = N - 1;
  while (b >= 0 && localscore[static_cast<std::size_t>(b)] <= threshold) beats[static_cast<std::size_t>(b--)] = 0;
}

// The tracker with a period per frame (`period[i]` indexes `tables`): a constant one is
// librosa 0.10.2's static tempo; several follow a tempo that changes (track_beats' segments).
std::vector<long long> track_with_periods(const std::vector<float>& onset, const std::vector<PeriodTables>& tables,
                                          const std::vector<int>& period, double tightness, bool trim) {
  const float tight = static_cast<float>(tightness);  // numba signature takes float32
  const std::vector<double> localscore = local_score(normalized_onsets(onset), tables, period);
  const DpResult dp = track_dp(localscore, tables, period, tight);
  const long long tail = last_beat(dp.cumscore);
  if (tail < 0) return {};

  // ref: __dp_backtrack into a boolean mask
  std::vector<char> beats(onset.size(), 0);
  for (long long b = tail; b >= 0; b = dp.backlink[static_cast<std::size_t>(b)]) beats[static_cast<std::size_t>(b)] = 1;
  trim_beats(localscore, trim, beats);

  std::vector<long long> out;
  for (std::size_t i = 0; i < beats.size(); ++i) if (beats[i]) out.push_back(static_cast<long long>(i));
  return out;
}

bool usable_envelope(const std::vector<float>& onset) {
  return onset.size() >= 2 && std::any_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; });
}

}  // namespace

std::vector<long long> beat_track_frames(const std::vector<float>& onset, double frame_rate,
                                         double bpm, double tightness, bool trim, bool fractional) {
  if (!usable_envelope(onset) || !(bpm > 0) || !(tightness > 0)) return {};
  // ref: librosa 0.10.2 __beat_tracker: frames_per_beat = np.round(frame_rate * 60 / bpm)
  //   (fractional: unrounded, not below 1)
  const double fpb = std::max(1.0, fractional ? frame_rate * 60.0 / bpm : round_half_even(frame_rate * 60.0 / bpm));
  const std::vector<PeriodTables> tables = {PeriodTables(fpb, static_cast<float>(tightness))};
  return track_with_periods(onset, tables, std::vector<int>(onset.size(), 0), tightness, trim);
}

std::vector<long long> beat_track_frames_sections(const std::vector<float>& onset, double frame_rate,
                                                  const std::vector<TempoSection>& sections, double tightness,
                                                  bool trim) {
  if (!usable_envelope(onset) || sections.empty() || !(tightness > 0)) return {};
  std::vector<PeriodTables> tables;
  std::vector<int> period(onset.size(), 0);
  for (std::size_t s = 0; s < sections.size(); ++s) {
    if (!(sections[s].bpm > 0)) return {};
    tables.emplace_back(std::max(1.0, frame_rate * 60.0 / sections[s].bpm), static_cast<float>(tightness));
    const auto from = static_cast<std::size_t>(std::clamp<long long>(std::llround(sections[s].start_s * frame_rate), 0,
                                                                    static_cast<long long>(onset.size())));
    std::fill(period.begin() + static_cast<long>(from), period.end(), static_cast<int>(s));
  }
  return track_with_periods(onset, tables, period, tightness, trim);
}

namespace {

// True when a and b are the same tempo or metrically related (one a multiple of the other by
// 2, 3, 3/2, 4/3, or their inverses): a tracker's octave choice, not a change of tempo.
bool same_or_metrical(double a, double b, double same_tol = 0.08, double ratio_tol = 0.04) {
  const double r = a / b;
  if (std::abs(std::log(r)) < std::log(1 + same_tol)) return true;
  for (double m : {2.0, 0.5, 3.0, 1.0 / 3.0, 1.5, 2.0 / 3.0, 4.0 / 3.0, 3.0 / 4.0})
    if (std::abs(std::log(r / m)) < std::log(1 + ratio_tol)) return true;
  return false;
}

// The median (the upper one for an even count) of local[first..last].
double run_median(const std::vector<double>& local, std::pair<std::size_t, std::size_t> run) {
  std::vector<double> v(local.begin() + static_cast<long>(run.first), local.begin() + static_cast<long>(run.second) + 1);
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

TempoOptions tempo_options(const BeatOptions& o) {
  TempoOptions t;
  t.start_bpm = o.start_bpm;
  t.refine = o.fractional_tempo;
  return t;
}

}  // namespace

std::vector<TempoSection> tempo_sections(const std::vector<float>& onset, double sr, int hop, double global_bpm,
                                         const BeatOptions& o) {
  const std::vector<TempoSection> one = {{0.0, global_bpm}};
  const double rate = sr / hop;
  const double duration = static_cast<double>(onset.size()) / rate;
  if (!(global_bpm > 0) || duration < 2 * o.min_section_s) return one;
  const TempoOptions t = tempo_options(o);
  // ref: the local tempo over 12 s windows every second (onset.h local_tempo).
  const std::vector<double> local = local_tempo(onset, sr, hop, t, 1.0, 12.0);
  // Runs of seconds whose local tempo is neither the global one nor metrically related to it;
  // gaps of up to 2 s inside a run are bridged.
  std::vector<std::pair<std::size_t, std::size_t>> runs;  // [first, last] seconds
  for (std::size_t b = 0; b < local.size(); ++b) {
    const bool differs = local[b] > 0 && !same_or_metrical(local[b], global_bpm);
    if (!differs) continue;
    if (!runs.empty() && b - runs.back().second <= 3)
      runs.back().second = b;
    else
      runs.push_back({b, b});
  }
  // Runs at one tempo (medians within 4 %) parted by a gap no longer than the shorter of them
  // are one run: a stretch of the other tempo can read as the global one for a few seconds (a
  // break, a riff that fits both).
  std::vector<std::pair<std::size_t, std::size_t>> merged;
  for (const auto& r : runs) {
    if (!merged.empty()) {
      auto& p = merged.back();
      const std::size_t gap = r.first - p.second - 1, shorter = std::min(p.second - p.first, r.second - r.first) + 1;
      if (gap <= shorter && std::abs(run_median(local, r) / run_median(local, p) - 1) < 0.04) {
        p.second = r.second;
        continue;
      }
    }
    merged.push_back(r);
  }
  std::vector<double> cuts;  // section starts (s) after the first
  for (const auto& run : merged) {
    const auto [first, last] = run;
    if (static_cast<double>(last - first + 1) < o.min_section_s) continue;
    // A steady other tempo: most of the run's local tempi within 4 % of their median or of a
    // metrical relative of it (the same tempo read at another level).
    const std::vector<double> v(local.begin() + static_cast<long>(first), local.begin() + static_cast<long>(last) + 1);
    const double med = run_median(local, run);
    const auto steady = std::count_if(v.begin(), v.end(), [&](double x) {
      return std::abs(x / med - 1) < 0.04 || same_or_metrical(x, med, 0.04, 0.04);
    });
    if (static_cast<double>(steady) < 0.8 * static_cast<double>(v.size())) continue;
    // ... that the run's envelope repeats clearly more strongly at it than at the global tempo
    // (or any metrical relative of it).
    const auto from = static_cast<std::size_t>(static_cast<double>(first) * rate);
    const auto to = std::min(onset.size(), static_cast<std::size_t>(static_cast<double>(last + 1) * rate));
    const std::vector<float> part(onset.begin() + static_cast<long>(from), onset.begin() + static_cast<long>(to));
    double other = 0;
    for (double m : {1.0, 2.0, 0.5, 3.0, 1.0 / 3.0, 1.5, 2.0 / 3.0, 4.0 / 3.0, 3.0 / 4.0})
      other = std::max(other, tempo_strength(part, sr, hop, global_bpm * m, t));
    // A run of twice the shortest section or more needs less: its strength is a mean over more
    // beats (a medley of 135 and 170.7 BPM: 1.32 over 57 s; a waltz's 16 s stretch at 5:3 of
    // its tempo: 1.32 too; docs/GENERATE.md "Tempo changes").
    const double needed = static_cast<double>(last - first + 1) >= 2 * o.min_section_s ? 1.25 : 1.5;
    if (tempo_strength(part, sr, hop, med, t) < needed * other) continue;
    const double start = static_cast<double>(first), end = static_cast<double>(last + 1);
    if (start > 1.0) cuts.push_back(start);
    if (end < duration - 1.0) cuts.push_back(end);
  }
  if (cuts.empty()) return one;
  std::sort(cuts.begin(), cuts.end());
  // Each section's tempo from its own part of the envelope; neighbours that agree are merged.
  std::vector<TempoSection> out;
  std::vector<double> bounds = {0.0};
  bounds.insert(bounds.end(), cuts.begin(), cuts.end());
  bounds.push_back(duration);
  for (std::size_t i = 0; i + 1 < bounds.size(); ++i) {
    const auto from = static_cast<std::size_t>(bounds[i] * rate), to = std::min(onset.size(), static_cast<std::size_t>(bounds[i + 1] * rate));
    if (to <= from + 2) continue;
    const std::vector<float> part(onset.begin() + static_cast<long>(from), onset.begin() + static_cast<long>(to));
    const double bpm = estimate_tempo(part, sr, hop, t);
    if (!(bpm > 0)) continue;
    if (!out.empty() && same_or_metrical(bpm, out.back().bpm)) continue;
    out.push_back({out.empty() ? 0.0 : bounds[i], bpm});
  }
  if (out.size() < 2) return one;
  return out;
}

BeatResult beat_track_onset(const std::vector<float>& onset, double sr, int hop, const BeatOptions& o) {
  o.validate();
  BeatResult r;
  if (std::none_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; })) return r;
  const double bpm = o.bpm ? *o.bpm : estimate_tempo(onset, sr, hop, tempo_options(o));
  r.tempo_bpm = bpm;
  if (!(bpm > 0)) return r;
  if (!o.bpm && o.follow_tempo_changes) {
    std::vector<TempoSection> sections = tempo_sections(onset, sr, hop, bpm, o);
    if (sections.size() > 1) {
      r.tempo_bpm = sections.front().bpm;
      r.sections = std::move(sections);
    }
  }
  const std::vector<long long> frames =
      r.sections.empty() ? beat_track_frames(onset, sr / hop, bpm, o.tightness, o.trim, o.fractional_tempo)
                         : beat_track_frames_sections(onset, sr / hop, r.sections, o.tightness, o.trim);
  r.beat_times_s.reserve(frames.size());
  // ref: librosa frames_to_time: frames * hop / sr
  for (long long f : frames) r.beat_times_s.push_back(static_cast<double>(f) * hop / sr);
  return r;
}

void BeatOptions::validate() const {
  if (bpm && !(*bpm > 0 && *bpm <= 1000)) throw usage_error("--bpm must be in (0, 1000], got ", *bpm);
  if (!(start_bpm > 0 && start_bpm <= 1000)) throw usage_error("beat options: start_bpm ", start_bpm, " must be in (0, 1000]");
  if (!(std::isfinite(tightness) && tightness >= 0)) throw usage_error("beat options: tightness ", tightness, " must be >= 0");
  if (!(std::isfinite(min_section_s) && min_section_s > 0))
    throw usage_error("beat options: min_section_s ", min_section_s, " must be > 0");
}

BeatResult track_beats(const Audio& audio, const BeatOptions& options) {
  options.validate();
  if (audio.samples.empty() || !(audio.sample_rate_hz > 0)) {
    throw input_error(audio.source, ": no audio samples to track beats in");
  }
  return beats_from_onset(audio, beat_onset_envelope(audio, options.source_bands_only), options);
}

BeatResult beats_from_onset(const Audio& audio, const std::vector<float>& onset, const BeatOptions& options) {
  options.validate();
  const bool silent = std::none_of(onset.begin(), onset.end(), [](float v) { return v != 0.0f; });
  const double duration = static_cast<double>(audio.samples.size()) / audio.sample_rate_hz;
  if (silent && options.bpm) {
    // docs/DESIGN.md §3: with --bpm, silence gets a grid at that tempo.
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

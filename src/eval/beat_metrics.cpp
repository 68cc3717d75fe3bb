#include "eval/beat_metrics.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

#include "base/error.h"

namespace df::eval {

namespace {

constexpr double kMaxTime = 30000.0;  // ref: mir_eval.beat.MAX_TIME
const double kNan = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// ref: mir_eval.beat._get_reference_beat_variations: the reference, the off-beat, double tempo,
// half tempo (odd beats) and half tempo (even beats).
std::vector<std::vector<double>> variations(const std::vector<double>& ref) {
  const std::size_t n = ref.size();
  std::vector<double> dbl;
  // np.interp(np.arange(0, n - 0.5, 0.5), np.arange(n), ref): 2n - 1 points
  if (n > 0) {
    for (std::size_t k = 0; k + 1 < 2 * n; ++k) {
      const std::size_t i = k / 2;
      if (k % 2 == 0) {
        dbl.push_back(ref[i]);
      } else {
        dbl.push_back((ref[i + 1] - ref[i]) * 0.5 + ref[i]);
      }
    }
  }
  std::vector<double> off, odd, even;
  for (std::size_t k = 1; k < dbl.size(); k += 2) off.push_back(dbl[k]);
  for (std::size_t k = 0; k < n; k += 2) odd.push_back(ref[k]);
  for (std::size_t k = 1; k < n; k += 2) even.push_back(ref[k]);
  return {ref, off, dbl, odd, even};
}

std::size_t argmin_abs_diff(double x, const std::vector<double>& v) {
  std::size_t best = 0;
  double bd = kInf;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double d = std::abs(x - v[i]);
    if (d < bd) {  // np.argmin: first minimum
      bd = d;
      best = i;
    }
  }
  return best;
}

double mean(const std::vector<double>& v) {
  if (v.empty()) return kNan;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double std_ddof1(const std::vector<double>& v) {
  if (v.size() < 2) return kNan;
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

double median(std::vector<double> v) {
  if (v.empty()) return kNan;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// np.linspace(a, b, num) as numpy computes it: i * step + a, the last point exactly b.
std::vector<double> linspace(double a, double b, int num) {
  std::vector<double> e(num);
  const double step = (b - a) / (num - 1);
  for (int i = 0; i < num; ++i) e[i] = i * step + a;
  e[num - 1] = b;
  return e;
}

}  // namespace

std::vector<std::pair<std::string, double>> BeatScores::named() const {
  return {{"F-measure", f_measure},
          {"Cemgil", cemgil},
          {"Cemgil Best Metric Level", cemgil_best_metric_level},
          {"Goto", goto_score},
          {"P-score", p_score},
          {"Correct Metric Level Continuous", cmlc},
          {"Correct Metric Level Total", cmlt},
          {"Any Metric Level Continuous", amlc},
          {"Any Metric Level Total", amlt},
          {"Information gain", information_gain}};
}

std::vector<double> trim_beats(const std::vector<double>& beats, double min_beat_time) {
  std::vector<double> out;
  for (double b : beats) if (b >= min_beat_time) out.push_back(b);  // ref: beats[beats >= min_beat_time]
  return out;
}

void validate_beats(const std::vector<double>& beats, const std::string& what) {
  // ref: mir_eval.util.validate_events(events, max_time=30000)
  for (std::size_t i = 0; i < beats.size(); ++i) {
    if (!std::isfinite(beats[i])) throw input_error(what, ": beat ", i, " is not a finite time");
    if (beats[i] > kMaxTime) {
      throw input_error(what, ": a beat at ", beats[i], " s is beyond the maximum of ", kMaxTime,
                        " s (are the times in seconds?)");
    }
    if (i > 0 && beats[i] < beats[i - 1]) throw input_error(what, ": beat times must be increasing");
  }
}

double f_measure(const std::vector<double>& ref, const std::vector<double>& est, double window) {
  if (est.empty() || ref.empty()) return 0.0;
  // ref: mir_eval.util.match_events: hits |ref - est| <= window (searchsorted left / right on
  //   the sorted reference), then a maximum bipartite matching (Hopcroft-Karp there; any maximum
  //   matching has the same size: Kuhn's augmenting paths here).
  std::vector<std::size_t> order(ref.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return ref[a] < ref[b]; });
  std::vector<double> sorted(ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) sorted[i] = ref[order[i]];
  std::vector<std::vector<std::size_t>> adj(est.size());
  for (std::size_t j = 0; j < est.size(); ++j) {
    const auto lo = std::lower_bound(sorted.begin(), sorted.end(), est[j] - window) - sorted.begin();
    const auto hi = std::upper_bound(sorted.begin(), sorted.end(), est[j] + window) - sorted.begin();
    for (auto i = lo; i < hi; ++i) adj[j].push_back(order[i]);
  }
  std::vector<long long> match_ref(ref.size(), -1);
  std::vector<std::size_t> seen(ref.size(), 0);
  std::size_t stamp = 0;
  std::function<bool(std::size_t)> augment = [&](std::size_t j) -> bool {
    for (std::size_t i : adj[j]) {
      if (seen[i] == stamp) continue;
      seen[i] = stamp;
      if (match_ref[i] < 0 || augment(static_cast<std::size_t>(match_ref[i]))) {
        match_ref[i] = static_cast<long long>(j);
        return true;
      }
    }
    return false;
  };
  std::size_t matched = 0;
  for (std::size_t j = 0; j < est.size(); ++j) {
    ++stamp;
    if (augment(j)) ++matched;
  }
  const double precision = static_cast<double>(matched) / est.size();
  const double recall = static_cast<double>(matched) / ref.size();
  if (precision == 0 && recall == 0) return 0.0;  // ref: mir_eval.util.f_measure (beta 1)
  return 2.0 * precision * recall / (precision + recall);
}

std::pair<double, double> cemgil(const std::vector<double>& ref, const std::vector<double>& est, double sigma) {
  if (est.empty() || ref.empty()) return {0.0, 0.0};
  // ref: mir_eval.beat.cemgil
  std::vector<double> acc;
  for (const auto& var : variations(ref)) {
    double a = 0;
    for (double beat : var) {
      double d = kInf;
      for (double e : est) d = std::min(d, std::abs(beat - e));
      a += std::exp(-(d * d) / (2.0 * sigma * sigma));
    }
    a /= 0.5 * static_cast<double>(est.size() + var.size());
    acc.push_back(a);
  }
  return {acc[0], *std::max_element(acc.begin(), acc.end())};
}

double goto_score(const std::vector<double>& ref, const std::vector<double>& est, double threshold,
                  double mu, double sigma) {
  if (est.empty() || ref.empty()) return 0.0;
  // ref: mir_eval.beat.goto
  const std::size_t n = ref.size();
  std::vector<double> beat_error(n, 1.0);
  for (std::size_t k = 1; k + 1 < n; ++k) {
    const double prev_interval = 0.5 * (ref[k] - ref[k - 1]);
    const double window_min = ref[k] - prev_interval;
    const double next_interval = 0.5 * (ref[k + 1] - ref[k]);
    const double window_max = ref[k] + next_interval;
    std::size_t count = 0;
    double hit = 0;
    for (double e : est) {
      if (e >= window_min && e < window_max) {
        ++count;
        hit = e;
      }
    }
    if (count != 1) {
      beat_error[k] = 1;
    } else {
      const double offset = hit - ref[k];
      beat_error[k] = offset < 0 ? offset / prev_interval : offset / next_interval;
    }
  }
  std::vector<long long> incorrect;
  for (std::size_t k = 0; k < n; ++k) if (std::abs(beat_error[k]) > threshold) incorrect.push_back(static_cast<long long>(k));
  bool criteria = false;
  std::vector<double> track;
  auto slice = [&](long long a, long long b) {  // Python beat_error[a:b] with negative indices
    const long long N = static_cast<long long>(n);
    if (a < 0) a += N;
    if (b < 0) b += N;
    a = std::clamp<long long>(a, 0, N);
    b = std::clamp<long long>(b, 0, N);
    std::vector<double> s;
    for (long long i = a; i < b; ++i) s.push_back(beat_error[i]);
    return s;
  };
  if (incorrect.size() < 3) {
    track = slice(incorrect.front() + 1, incorrect.back() - 1);
    criteria = true;
  } else {
    long long track_len = 0;
    std::size_t track_start = 0;
    for (std::size_t i = 0; i + 1 < incorrect.size(); ++i) {
      const long long d = incorrect[i + 1] - incorrect[i];
      if (d > track_len) {
        track_len = d;
        track_start = i;
      }
    }
    if (static_cast<double>(track_len - 1) > 0.25 * (static_cast<double>(n) - 2.0)) {
      criteria = true;
      track = slice(incorrect[track_start], incorrect[track_start + 1] + 1);
    }
  }
  if (criteria) {
    std::vector<double> abs_track(track.size());
    for (std::size_t i = 0; i < track.size(); ++i) abs_track[i] = std::abs(track[i]);
    // NaN (empty track, or one value for the ddof=1 std) fails both comparisons, as in numpy.
    if (mean(abs_track) < mu && std_ddof1(track) < sigma) return 1.0;
  }
  return 0.0;
}

double p_score(const std::vector<double>& ref, const std::vector<double>& est, double threshold) {
  if (est.size() <= 1 || ref.size() <= 1) return 0.0;
  // ref: mir_eval.beat.p_score: 10 ms impulse trains, correlation summed over lags within
  //   round(0.2 * median inter-annotation interval), divided by the longer sequence's length.
  const int sampling_rate = 100;
  const double offset = std::min(*std::min_element(est.begin(), est.end()), *std::min_element(ref.begin(), ref.end()));
  auto indices = [&](const std::vector<double>& b) {
    std::vector<long long> idx;
    for (double t : b) idx.push_back(static_cast<long long>(std::ceil((t - offset) * sampling_rate)));
    std::sort(idx.begin(), idx.end());
    idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
    return idx;
  };
  const std::vector<long long> ri = indices(ref), ei = indices(est);
  std::vector<double> intervals;
  for (std::size_t i = 1; i < ri.size(); ++i) intervals.push_back(static_cast<double>(ri[i] - ri[i - 1]));
  if (intervals.empty()) return 0.0;  // guard: mir_eval fails on int(round(nan))
  const long long win = static_cast<long long>(std::nearbyint(threshold * median(intervals)));
  double count = 0;
  for (long long e : ei) {
    const auto lo = std::lower_bound(ri.begin(), ri.end(), e - win);
    const auto hi = std::upper_bound(ri.begin(), ri.end(), e + win);
    count += static_cast<double>(hi - lo);
  }
  return count / static_cast<double>(std::max(est.size(), ref.size()));
}

Continuity continuity(const std::vector<double>& ref, const std::vector<double>& est,
                      double phase_threshold, double period_threshold) {
  Continuity c;
  if (est.size() <= 1 || ref.size() <= 1) return c;
  // ref: mir_eval.beat.continuity
  std::vector<double> cont, total;
  const std::size_t ne = est.size();
  for (const auto& var : variations(ref)) {
    const std::size_t nv = var.size();
    const std::size_t n_ann = std::max(nv, ne);
    std::vector<char> used(n_ann, 0);
    std::vector<double> success(n_ann, 0.0);
    for (std::size_t m = 0; m < ne; ++m) {
      int ok = 0;
      const std::size_t nearest = argmin_abs_diff(est[m], var);
      const double min_diff = std::abs(est[m] - var[nearest]);
      if (!used[nearest]) {
        double phase, period;
        if (m == 0 || nearest == 0) {
          double ref_interval;
          if (nearest + 1 < nv) {
            ref_interval = var[nearest + 1] - var[nearest];
          } else {
            ref_interval = var[nearest] - var[nearest == 0 ? nv - 1 : nearest - 1];  // Python index -1
          }
          if (ref_interval == 0) {
            phase = min_diff == 0 ? 1.0 : kInf;
          } else {
            phase = std::abs(min_diff / ref_interval);
          }
          const double est_interval = m + 1 < ne ? est[m + 1] - est[m] : est[m] - est[m - 1];
          if (ref_interval == 0) {
            period = est_interval == 0 ? 0.0 : kInf;
          } else {
            period = std::abs(1.0 - est_interval / ref_interval);
          }
        } else {
          const double ref_interval = var[nearest] - var[nearest - 1];
          phase = std::abs(min_diff / ref_interval);
          const double est_interval = est[m] - est[m - 1];
          period = std::abs(1.0 - est_interval / ref_interval);
        }
        if (phase < phase_threshold && period < period_threshold) {
          used[nearest] = 1;
          ok = 1;
        }
      }
      success[m] = ok;
    }
    // longest run of successes (zeros padded at both ends), over n_ann beats
    std::size_t longest = 0, run = 0;
    double sum = 0;
    for (std::size_t i = 0; i < n_ann; ++i) {
      sum += success[i];
      if (success[i] != 0) {
        longest = std::max(longest, ++run);
      } else {
        run = 0;
      }
    }
    cont.push_back(static_cast<double>(longest) / static_cast<double>(n_ann));
    total.push_back(sum / static_cast<double>(n_ann));
  }
  c.cmlc = cont[0];
  c.cmlt = total[0];
  c.amlc = *std::max_element(cont.begin(), cont.end());
  c.amlt = *std::max_element(total.begin(), total.end());
  return c;
}

namespace {

// ref: mir_eval.beat._get_entropy
double beat_error_entropy(const std::vector<double>& ref, const std::vector<double>& est, int bins) {
  const std::size_t nr = ref.size();
  std::vector<double> err(est.size());
  for (std::size_t k = 0; k < est.size(); ++k) {
    std::size_t closest = 0;
    double bd = kInf;
    for (std::size_t i = 0; i < nr; ++i) {
      const double d = std::abs(est[k] - ref[i]);
      if (d < bd) {
        bd = d;
        closest = i;
      }
    }
    const double absolute_error = est[k] - ref[closest];
    double interval = 0;
    if (closest == 0) interval = 0.5 * (ref[1] - ref[0]);
    if (closest == nr - 1) {
      interval = 0.5 * (ref[nr - 1] - ref[nr - 2]);
    } else {
      if (absolute_error < 0) {
        // Python ref[closest - 1] is ref[-1] (the last beat) when closest == 0
        const double start = ref[closest];
        const double end = ref[closest == 0 ? nr - 1 : closest - 1];
        interval = 0.5 * (start - end);
      } else {
        interval = 0.5 * (ref[closest + 1] - ref[closest]);
      }
    }
    const double e = 0.5 * absolute_error / interval;
    // np.mod(e + 0.5, -1) + 0.5: fmod, then shifted to the divisor's sign (zero -> -0.0)
    double m = std::fmod(e + 0.5, -1.0);
    if (m != 0 && m > 0) m += -1.0;
    err[k] = m + 0.5;
  }
  const std::vector<double> edges = linspace(-0.5, 0.5, bins + 1);
  std::vector<double> counts(bins, 0.0);
  double total = 0;
  for (double e : err) {
    if (!(e >= edges.front() && e <= edges.back())) continue;  // also drops NaN
    long long idx = std::upper_bound(edges.begin(), edges.end(), e) - edges.begin() - 1;
    if (idx >= bins) idx = bins - 1;
    counts[idx] += 1;
    total += 1;
  }
  double h = 0;
  for (double c : counts) {
    double p = c / total;
    if (p == 0) p = 1;  // zero bins contribute 0 (NaN stays NaN when total is 0)
    h -= p * std::log2(p);
  }
  return h;
}

}  // namespace

double information_gain(const std::vector<double>& ref, const std::vector<double>& est, int bins) {
  if (est.size() <= 1 || ref.size() <= 1) return 0.0;
  // ref: mir_eval.beat.information_gain
  const double fwd = beat_error_entropy(ref, est, bins);
  const double bwd = beat_error_entropy(est, ref, bins);
  const double norm = std::log2(static_cast<double>(bins));
  return fwd > bwd ? (norm - fwd) / norm : (norm - bwd) / norm;
}

BeatScores evaluate_beats(const std::vector<double>& reference, const std::vector<double>& estimated,
                          double min_beat_time) {
  validate_beats(reference, "reference beats");
  validate_beats(estimated, "estimated beats");
  const std::vector<double> ref = trim_beats(reference, min_beat_time);
  const std::vector<double> est = trim_beats(estimated, min_beat_time);
  BeatScores s;
  s.f_measure = f_measure(ref, est);
  std::tie(s.cemgil, s.cemgil_best_metric_level) = cemgil(ref, est);
  s.goto_score = goto_score(ref, est);
  s.p_score = p_score(ref, est);
  const Continuity c = continuity(ref, est);
  s.cmlc = c.cmlc;
  s.cmlt = c.cmlt;
  s.amlc = c.amlc;
  s.amlt = c.amlt;
  s.information_gain = information_gain(ref, est);
  return s;
}

}  // namespace df::eval

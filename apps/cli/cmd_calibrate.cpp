// danceformer calibrate --data FILE --model M -o OUT [--split train] [--seed N] [--max-gain G]
//                       [--limb-rounds N] [--offset-gain G] [--coarse-offset-gain G] [--max-key-bpm B]
//                       [--coarse-pulse-depth D]
// Fits the energy calibration of a two-stage model (model::EnergyCalibration, docs/MODEL.md
// "Energy calibration") on a prepared dataset's pairs and writes the model with it (atomically).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "audio/features.h"
#include "base/error.h"
#include "base/log.h"
#include "command.h"
#include "curves/spline_offsets.h"
#include "data/dataset.h"
#include "data/key_grid.h"
#include "eval/dance_measures.h"
#include "eval/motion_metrics.h"
#include "evaluate_data.h"
#include "model/formats.h"
#include "model/generator.h"
#include "model/model_file.h"
#include "pipeline/energy.h"
#include "pipeline/key_times.h"
#include "pipeline/pipeline.h"

namespace {

struct CalibrateOptions {
  std::string data, model, output, split = "train";
  std::uint64_t seed = 1;
  double max_gain = 2;
  int limb_rounds = 5;
  double offset_gain = 1;         // 0: fitted (fit_offset_gain)
  double coarse_offset_gain = 0;  // 0: fitted (fit_coarse_offset_gain)
  double max_key_bpm = df::pipeline::Options{}.max_key_bpm;  // which pairs generate keys coarsely
  double coarse_pulse_depth = -1;  // < 0: fitted (fit_coarse_pulse_depth)
};

struct Fit {
  double log_scale = 0, exponent = 1, r2 = 0;
};

// Ordinary least squares of y on x with the slope held to [0, 4] (the line then through the
// means; ref: Wasserman 2004, "All of Statistics", §13.1). Equal x's: the slope 1, a constant ratio.
Fit least_squares(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) mx += x[i] / n, my += y[i] / n;
  double sxx = 0, sxy = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
    syy += (y[i] - my) * (y[i] - my);
  }
  Fit f;
  f.exponent = sxx > 1e-12 ? std::clamp(sxy / sxx, 0.0, 4.0) : 1;
  f.log_scale = my - f.exponent * mx;
  double sse = 0;
  for (size_t i = 0; i < x.size(); ++i) sse += std::pow(y[i] - f.log_scale - f.exponent * x[i], 2);
  f.r2 = syy > 0 ? 1 - sse / syy : 0;
  return f;
}

// dance_check.py's limb speed of a clip (eval/dance_measures.h), m/s.
double limb_speed_m_per_s(const df::motion::MotionClip& clip, const std::string& name) {
  return df::eval::limb_speed_m_per_s(df::eval::clip_joints(clip, df::eval::kDanceMeasuresFps, name));
}

// Stage 2's offset gain (config.h EnergyCalibration::offset_gain): stage 2
// on each pair's own key poses and segment features, as it was trained, against the pair's
// fitted curves (its labels, offsets measured from the model's base, curves/spline_offsets.h);
// the ratio of the mean absolute deviation from the train labels' mean of the labels' inner-knot
// offsets d1, d2 to the predictions', each offset in units of its labels' std so that every
// curve counts alike (the root's metres beside a finger of quaternion). A regression's prediction
// of an unpredictable part is its mean, so the ratio is the amplitude the L2 loss took away (as
// the key-speed fit is for stage 1): the prepared beats, keys and curves. Held to
// [kMinOffsetGain, kMaxOffsetGain]; 1 for a model without label statistics.
struct OffsetFit {
  double label_sum = 0, predicted_sum = 0;  // of |offset - mean| / std
  long count = 0;
  void add(const df::model::Generator& gen, const std::vector<df::audio::StepFeatures>& per_segment,
           const std::vector<df::motion::Pose>& keys, const std::vector<double>& times,
           const std::vector<std::array<df::curves::TcbParams, df::curves::kNumCurves>>& segments, std::uint64_t seed) {
    namespace model = df::model;
    const model::FeatureStats& st = gen.config().targets2;
    const auto predicted = gen.generate_curve_params(per_segment, keys, seed, true);
    df::curves::RawCurves labels;
    labels.beat_times_s = times;
    labels.key_poses = keys;
    labels.segments = segments;
    if (gen.config().curve_offsets == model::CurveOffsetBase::kSpline) df::curves::add_spline_offsets(labels, -1);
    for (size_t s = 0; s < predicted.size(); ++s) {
      const model::CurveParamVector y = model::encode_curve_params(labels.segments[s]);
      for (const int i : model::kOffsetParamIndices) {
        label_sum += std::abs(y[i] - st.mean[i]) / st.std[i];
        predicted_sum += std::abs(predicted[s][i] - st.mean[i]) / st.std[i];
        ++count;
      }
    }
  }
  bool measured() const { return count > 0 && predicted_sum > 0; }
  double label_mad() const { return count > 0 ? label_sum / static_cast<double>(count) : 0; }
  double predicted_mad() const { return count > 0 ? predicted_sum / static_cast<double>(count) : 0; }
  double ratio() const { return measured() ? label_sum / predicted_sum : 1; }
  double gain() const { return std::clamp(ratio(), df::model::kMinOffsetGain, df::model::kMaxOffsetGain); }
};
OffsetFit fit_offset_gain(const df::model::Generator& gen, const std::vector<const df::data::PairRecord*>& pairs,
                          std::uint64_t seed, const std::string& data) {
  OffsetFit fit;
  if (gen.config().targets2.mean.empty()) return fit;
  for (const auto* p : pairs) {
    if (p->segments.size() != p->per_segment.size() || p->key_poses.size() != p->per_segment.size() + 1)
      throw df::input_error(data, ": pair '", p->name, "' has ", p->segments.size(), " fitted segments and ",
                            p->key_poses.size(), " key poses for ", p->per_segment.size(), " segment features");
    fit.add(gen, p->per_segment, p->key_poses, p->beat_times_s, p->segments, seed);
  }
  return fit;
}

// A pair the limb-speed fits below measure: keyed on every beat (every 1, as `evaluate` keys it)
// or on every every-th beat (as `generate` keys a song above --max-key-bpm), and its dancer's
// log limb speed on the same window.
struct LimbPair {
  const df::data::PairRecord* pair;
  int every;
  double log_ref;
};
LimbPair limb_pair(const df::data::PairRecord& p, int every) {
  const df::motion::MotionClip ref =
      every == 1 ? df::cli::reference_pair_clip(p) : df::cli::reference_grid_pair_clip(p, every);
  return {&p, every, std::log(limb_speed_m_per_s(ref, p.name))};
}

// r, the mean over the pairs of log(dancer's limb speed / the dance's), the dances made with
// `file`'s calibration as it stands.
double limb_log_ratio(const df::model::ModelFile& file, const std::string& source, const std::vector<LimbPair>& pairs,
                      const CalibrateOptions& o) {
  const df::model::Generator gen(file, source);
  double r = 0;
  for (const LimbPair& c : pairs) {
    const df::motion::MotionClip dance = c.every == 1
                                             ? df::cli::danceformer_pair_clip(gen, *c.pair, o.seed)
                                             : df::cli::danceformer_grid_pair_clip(gen, *c.pair, c.every, o.seed);
    const double v = limb_speed_m_per_s(dance, c.pair->name);
    if (!(v > 0)) throw df::input_error(o.data, ": pair '", c.pair->name, "': a generated dance that does not move");
    r += (c.log_ref - std::log(v)) / static_cast<double>(pairs.size());
  }
  return r;
}

// The secant rounds of both limb-speed fits below: each round measures r(x) (limb_log_ratio) and
// moves x by a secant step through the last two rounds (the first: as if the response were
// proportional, slope -1), so that r reaches 0 (ref: the secant method, Press et al., "Numerical
// Recipes", 3rd ed., §9.2). The rounds stop when |r| < 0.01 (1 %), when the last step moved r by
// less than min_response times the step (the dance no longer follows x), or when the next step
// would leave [lo, hi]. The round with the smallest |r| is kept.
struct SecantFit {
  double x = 0, r = 0;  // of the kept round
  int rounds = 0;
  std::string stop;     // why the rounds ended
};
struct SecantStops {
  double min_response;
  const char *no_response, *at_bound;
};
template <class RoundR>
SecantFit secant_rounds(double x0, double lo, double hi, int rounds, const SecantStops& stops, RoundR&& r_of) {
  double x = x0, prev_x = 0, prev_r = 0;
  SecantFit fit{x0, 0, 0, "the rounds (--limb-rounds) ran out"};
  for (int round = 1; round <= rounds; ++round) {
    const double r = r_of(round, x);
    fit.rounds = round;
    if (round == 1 || std::abs(r) < std::abs(fit.r)) fit.x = x, fit.r = r;
    if (std::abs(r) < 0.01) {
      fit.stop = "within 1 %";
      break;
    }
    const double slope = round == 1 ? -1.0 : (r - prev_r) / (x - prev_x);
    if (round > 1 && !(slope < -stops.min_response)) {
      fit.stop = stops.no_response;
      break;
    }
    const double next = std::clamp(x - r / slope, lo, hi);
    if (std::abs(next - x) < 1e-6) {
      fit.stop = stops.at_bound;
      break;
    }
    prev_x = x, prev_r = r;
    x = next;
  }
  return fit;
}

// The second part of the fit (docs/MODEL.md "Energy calibration", "Limb speed"): the key-speed
// fit matches the key poses' motion, but what a user sees is the dense motion stage 2, the
// curves and the cleanup make between them, and on the train pairs that moves less than the
// dancers (smaller path ratios). Each round generates every pair's dance exactly as `evaluate`
// does (evaluate_data.h) with the calibration so far; x is log_scale, a factor on every target key
// speed. The limb speed answers less than proportionally (stage 2's own motion, the gains'
// bound), and not at all once the gains are at their bound: a step that moved r by less than a
// quarter of a proportional response stops the rounds, as does log_scale more than log(max_gain)
// from the key-speed fit.
SecantFit fit_limb_speed(df::model::ModelFile& file, const std::string& source,
                         const std::vector<const df::data::PairRecord*>& pairs, const CalibrateOptions& o) {
  std::vector<LimbPair> measured;
  for (const auto* p : pairs) measured.push_back(limb_pair(*p, 1));
  const double x0 = file.config.energy.log_scale, reach = std::log(o.max_gain);
  const SecantFit fit = secant_rounds(
      x0, x0 - reach, x0 + reach, o.limb_rounds,
      {0.25, "the limb speed no longer follows the target (the gains' bound)",
       "log_scale at log(max gain) from the key-speed fit"},
      [&](int round, double x) {
        file.config.energy.log_scale = x;
        const double r = limb_log_ratio(file, source, measured, o);
        std::fprintf(stderr,
                     "calibrate: limb speed round %d: log_scale %.4f, dancers / dances = %.4f (geometric mean over %zu "
                     "pairs)\n",
                     round, x, std::exp(r), pairs.size());
        return r;
      });
  file.config.energy.log_scale = fit.x;
  return fit;
}

// The key grid `generate` would give a pair's beats at --max-key-bpm (pipeline/key_times.h
// key_grid): 1 every beat, k > 1 every k-th beat, 0 a coarser grid of fewer than 2 keys (which the
// coarse fits below leave out, as generate would key that song on cover keys only).
int pair_key_every(const df::data::PairRecord& p, double max_key_bpm) {
  int every = 1;
  df::pipeline::key_grid(p.beat_times_s, max_key_bpm, &every);
  return every == 1 || df::data::key_grid_beats(p.beat_times_s.size(), every, 0).size() >= 2 ? every : 0;
}

// The coarse grids' offset gain (config.h EnergyCalibration::coarse_offset_gain; docs/MODEL.md
// "Energy calibration"): the limb-speed step for the pairs that `generate` keys on a coarser grid
// (their beats' tempo above --max-key-bpm, pipeline/key_times.h key_grid), each keyed as generate
// keys it (evaluate_data.h danceformer_grid_pair_clip); x is log(gain) from 0 (gain 1), within
// [kMinOffsetGain, kMaxOffsetGain]. The gain scales the offsets, which answer less than
// proportionally in the limb speed (the keys' motion stays), so every step that moves r the right
// way counts. After the limb step: the every-beat dances do not see this gain, the coarse ones
// see log_scale.
struct CoarseFit {
  SecantFit fit;
  std::size_t pairs = 0;
};
CoarseFit fit_coarse_offset_gain(df::model::ModelFile& file, const std::string& source,
                                 const std::vector<const df::data::PairRecord*>& all, const CalibrateOptions& o) {
  std::vector<LimbPair> coarse;
  for (const auto* p : all)
    if (const int every = pair_key_every(*p, o.max_key_bpm); every > 1) coarse.push_back(limb_pair(*p, every));
  CoarseFit out;
  out.pairs = coarse.size();
  file.config.energy.coarse_offset_gain = 1;
  if (coarse.empty()) return out;
  std::string names;
  for (const auto& c : coarse) names += " " + c.pair->name + " (every " + std::to_string(c.every) + ")";
  std::fprintf(stderr, "calibrate: the %s pairs above %g BPM:%s\n", o.split.c_str(), o.max_key_bpm, names.c_str());
  out.fit = secant_rounds(
      0, std::log(df::model::kMinOffsetGain), std::log(df::model::kMaxOffsetGain), o.limb_rounds,
      {0.0, "the limb speed no longer follows the gain", "the gain at its bound"}, [&](int round, double x) {
        file.config.energy.coarse_offset_gain = std::exp(x);
        const double r = limb_log_ratio(file, source, coarse, o);
        std::fprintf(stderr,
                     "calibrate: coarse offset gain round %d: gain %.4f, dancers / dances = %.4f (geometric mean over "
                     "%zu pairs above %g BPM)\n",
                     round, std::exp(x), std::exp(r), coarse.size(), o.max_key_bpm);
        return r;
      });
  file.config.energy.coarse_offset_gain = std::exp(out.fit.x);
  return out;
}

// The coarse grids' beat pulse (config.h EnergyCalibration::coarse_pulse_depth; docs/MODEL.md
// "Coarse beat pulse"). A dance keyed on every beat slows at its keys, the beats; keyed on every
// k-th beat its curves pass the beats between keys, and the keys themselves, at speed. The
// measure is a dance's beat consistency above chance on its pair's beats (eval::beat_alignment:
// BC minus its mean over 30 random beat phases, the clip at 60 fps, as dance_check.py measures a
// .glb); the target is its mean over the pairs `generate` keys on every beat, their dances as
// `evaluate` makes them; the depth is the smallest in [0, kMaxPulseDepth] (bisection, 7 rounds:
// to 0.9 / 128) at which the mean over the pairs keyed coarsely (danceformer_grid_pair_clip, the
// pulse beats the pair's) meets it: as far above chance on a coarse grid as on every beat, no
// further. 0 when the coarse pairs meet it without a pulse, 0.9 (said) when even that does not.
// After the coarse offset gain: the
// pulse plays the dance that gain makes.
struct PulseFit {
  double target = 0, margin0 = 0, margin = 0;
  std::size_t every_pairs = 0, coarse_pairs = 0;
};
double beat_margin(const df::motion::MotionClip& dance, const df::data::PairRecord& p, std::size_t last_beat) {
  std::vector<double> beats;
  for (std::size_t k = 0; k <= last_beat; ++k) beats.push_back(p.beat_times_s[k] - p.beat_times_s[0]);
  const df::eval::BeatAlignment a =
      df::eval::beat_alignment(df::eval::clip_joints(dance, df::eval::kDanceMeasuresFps, p.name, false), beats);
  return a.bc01 - a.bc01_chance;
}
PulseFit fit_coarse_pulse_depth(df::model::ModelFile& file, const std::string& source,
                                const std::vector<const df::data::PairRecord*>& all, const CalibrateOptions& o) {
  std::vector<const df::data::PairRecord*> every_beat;
  std::vector<std::pair<const df::data::PairRecord*, int>> coarse;
  for (const auto* p : all) {
    const int every = pair_key_every(*p, o.max_key_bpm);
    if (every == 1)
      every_beat.push_back(p);
    else if (every > 1)
      coarse.emplace_back(p, every);
  }
  PulseFit out;
  out.every_pairs = every_beat.size();
  out.coarse_pairs = coarse.size();
  file.config.energy.coarse_pulse_depth = 0;
  if (every_beat.empty() || coarse.empty()) return out;
  {
    const df::model::Generator gen(file, source);
    for (const auto* p : every_beat)
      out.target += beat_margin(df::cli::danceformer_pair_clip(gen, *p, o.seed), *p, p->beat_times_s.size() - 1) /
                    static_cast<double>(every_beat.size());
  }
  auto coarse_margin = [&](double depth) {
    file.config.energy.coarse_pulse_depth = depth;
    const df::model::Generator gen(file, source);
    double m = 0;
    for (const auto& [p, every] : coarse)
      m += beat_margin(df::cli::danceformer_grid_pair_clip(gen, *p, every, o.seed), *p,
                       df::data::key_grid_beats(p->beat_times_s.size(), every, 0).back()) /
           static_cast<double>(coarse.size());
    std::fprintf(stderr,
                 "calibrate: coarse beat pulse depth %.4f: BC - chance %.4f on the %zu pairs above %g BPM (target %.4f, "
                 "the mean over the %zu pairs keyed on every beat)\n",
                 depth, m, coarse.size(), o.max_key_bpm, out.target, every_beat.size());
    return m;
  };
  out.margin0 = out.margin = coarse_margin(0);
  if (out.margin0 >= out.target) return out;
  double lo = 0, hi = df::curves::kMaxPulseDepth, at_hi = coarse_margin(hi);
  for (int round = 0; round < 7 && at_hi >= out.target; ++round) {
    const double mid = (lo + hi) / 2, m = coarse_margin(mid);
    if (m >= out.target)
      hi = mid, at_hi = m;
    else
      lo = mid;
  }
  file.config.energy.coarse_pulse_depth = hi;
  out.margin = at_hi;
  return out;
}

void run_calibrate(const CalibrateOptions& o) {
  if (!(o.max_gain >= 1 && o.max_gain <= 10)) throw df::usage_error("--max-gain must be in [1, 10], got ", o.max_gain);
  if (!(o.limb_rounds >= 0 && o.limb_rounds <= 10))
    throw df::usage_error("--limb-rounds must be in [0, 10], got ", o.limb_rounds);
  for (const auto& [name, g] : {std::pair{"--offset-gain", o.offset_gain}, std::pair{"--coarse-offset-gain", o.coarse_offset_gain}})
    if (g != 0 && !(g >= df::model::kMinOffsetGain && g <= df::model::kMaxOffsetGain))
      throw df::usage_error(name, " must be 0 (fitted) or in [", df::model::kMinOffsetGain, ", ",
                            df::model::kMaxOffsetGain, "], got ", g);
  if (!(o.coarse_pulse_depth < 0) && !(o.coarse_pulse_depth >= 0 && o.coarse_pulse_depth <= df::curves::kMaxPulseDepth))
    throw df::usage_error("--coarse-pulse-depth must be negative (fitted) or in [0, ", df::curves::kMaxPulseDepth,
                          "], got ", o.coarse_pulse_depth);
  df::pipeline::Options keying;
  keying.max_key_bpm = o.max_key_bpm;
  df::pipeline::check_options(keying);
  df::model::ModelFile file = df::model::read_model_file(o.model);
  if (!file.config.has_stage2()) throw df::usage_error("calibrate: ", o.model, " is not a two-stage model");
  if ((o.offset_gain != 1 || (o.coarse_offset_gain != 1 && o.coarse_offset_gain != 0)) && file.config.targets2.mean.empty())
    throw df::usage_error("calibrate: ", o.model,
                          " has no label statistics (targets2): --offset-gain / --coarse-offset-gain scale stage 2's "
                          "offsets about their mean");
  file.config.energy = {};  // the fit is of the network's own key poses
  const df::model::Generator gen(file, o.model);
  const df::data::Dataset ds = df::data::load_dataset(o.data);
  std::vector<double> log_gen, log_ref;
  std::vector<double> local_gen, local_ref;  // log(local key speed / the song's), every key of every pair
  std::vector<const df::data::PairRecord*> fitted;
  std::fprintf(stderr, "%-14s %10s %10s   (key speed, m/s)\n", "pair", "generated", "dancer");
  for (const auto& p : ds.pairs) {
    if (p.split != o.split) continue;
    if (p.beat_times_s.size() < 3) throw df::input_error(o.data, ": pair '", p.name, "' has fewer than 3 beats");
    if (p.per_beat.size() != p.beat_times_s.size())
      throw df::input_error(o.data, ": pair '", p.name, "' has ", p.per_beat.size(), " beat features for ",
                            p.beat_times_s.size(), " beats");
    for (size_t k = 1; k < p.beat_times_s.size(); ++k)
      if (!(p.beat_times_s[k] > p.beat_times_s[k - 1]))
        throw df::input_error(o.data, ": pair '", p.name, "': beat ", k, " is not after beat ", k - 1);
    const std::vector<df::motion::Pose> keys = gen.generate_key_poses(p.per_beat, o.seed).poses;
    std::vector<df::motion::Pose> ref;
    for (double t : p.beat_times_s) ref.push_back(p.motion.sample(t));
    const std::vector<double> sg = df::pipeline::interval_speeds_m_per_s(keys, p.beat_times_s);
    const std::vector<double> sr = df::pipeline::interval_speeds_m_per_s(ref, p.beat_times_s);
    const double vg = df::pipeline::key_speed_m_per_s(sg), vr = df::pipeline::key_speed_m_per_s(sr);
    std::fprintf(stderr, "%-14s %10.4f %10.4f\n", p.name.c_str(), vg, vr);
    if (!(vg > 0) || !(vr > 0)) throw df::input_error(o.data, ": pair '", p.name, "': a dance that does not move");
    log_gen.push_back(std::log(vg));
    log_ref.push_back(std::log(vr));
    fitted.push_back(&p);
    const int n = static_cast<int>(keys.size());
    const auto lg = df::pipeline::local_key_speeds_m_per_s(sg, n);
    const auto lr = df::pipeline::local_key_speeds_m_per_s(sr, n);
    for (int k = 0; k < n; ++k) {
      if (!(lg[static_cast<size_t>(k)] > 0) || !(lr[static_cast<size_t>(k)] > 0)) continue;
      local_gen.push_back(std::log(lg[static_cast<size_t>(k)] / vg));
      local_ref.push_back(std::log(lr[static_cast<size_t>(k)] / vr));
    }
  }
  if (log_gen.size() < 3)
    throw df::input_error(o.data, ": the split '", o.split, "' has ", log_gen.size(), " pairs; calibrate needs 3");
  const Fit f = least_squares(log_gen, log_ref);
  // Within the songs: the slope only (the intercept is the song's level, which f gives).
  const Fit local = least_squares(local_gen, local_ref);
  file.config.energy.log_scale = f.log_scale;
  file.config.energy.exponent = f.exponent;
  file.config.energy.local_exponent = local.exponent;
  file.config.energy.max_gain = o.max_gain;
  file.config.energy.pairs = static_cast<int>(log_gen.size());
  file.config.energy.split = o.split;
  const OffsetFit offsets = fit_offset_gain(gen, fitted, o.seed, o.data);
  file.config.energy.offset_gain = o.offset_gain > 0 ? o.offset_gain : offsets.gain();
  file.config.energy.coarse_offset_gain = o.coarse_offset_gain > 0 ? o.coarse_offset_gain : 1;
  file.config.validate(o.output);
  std::fprintf(stderr,
               "calibrate: log(dancer) = %.4f + %.4f log(generated) over %zu %s pairs (R^2 %.3f); within the songs "
               "%.4f (R^2 %.3f, %zu keys); gain at most %g\n",
               f.log_scale, f.exponent, log_gen.size(), o.split.c_str(), f.r2, local.exponent, local.r2,
               local_gen.size(), o.max_gain);
  std::fprintf(stderr,
               "calibrate: stage 2's offsets d1, d2 on the dancers' key poses: mean |deviation| %.6f against the "
               "labels' %.6f (their std units), ratio %.6f; offset gain %.6f (%s)\n",
               offsets.predicted_mad(), offsets.label_mad(), offsets.ratio(), file.config.energy.offset_gain,
               o.offset_gain == 0 ? "the ratio held to [0.25, 4], --offset-gain 0" : "--offset-gain");
  if (o.limb_rounds > 0) {
    const SecantFit limb = fit_limb_speed(file, o.model, fitted, o);
    std::fprintf(stderr, "calibrate: limb speed: log_scale %.4f (the key-speed fit %+.4f), dancers / dances %.4f after %d round(s): %s\n",
                 file.config.energy.log_scale, file.config.energy.log_scale - f.log_scale, std::exp(limb.r),
                 limb.rounds, limb.stop.c_str());
    file.config.validate(o.output);
  }
  if (o.coarse_offset_gain == 0) {
    if (file.config.targets2.mean.empty() || o.limb_rounds == 0) {
      std::fprintf(stderr, "calibrate: coarse offset gain 1 (%s)\n",
                   o.limb_rounds == 0 ? "--limb-rounds 0" : "the model has no label statistics");
    } else {
      const CoarseFit c = fit_coarse_offset_gain(file, o.model, fitted, o);
      if (c.pairs == 0)
        std::fprintf(stderr, "calibrate: coarse offset gain 1 (no %s pair is keyed on a coarser grid at --max-key-bpm %g)\n",
                     o.split.c_str(), o.max_key_bpm);
      else
        std::fprintf(stderr,
                     "calibrate: coarse offset gain %.4f, dancers / dances %.4f on the %zu pairs above %g BPM after %d "
                     "round(s): %s\n",
                     file.config.energy.coarse_offset_gain, std::exp(c.fit.r), c.pairs, o.max_key_bpm, c.fit.rounds,
                     c.fit.stop.c_str());
    }
    file.config.validate(o.output);
  }
  if (!(o.coarse_pulse_depth < 0)) {
    file.config.energy.coarse_pulse_depth = o.coarse_pulse_depth;
  } else {
    const PulseFit p = fit_coarse_pulse_depth(file, o.model, fitted, o);
    if (p.coarse_pairs == 0 || p.every_pairs == 0)
      std::fprintf(stderr, "calibrate: coarse beat pulse 0 (no %s pair keyed %s at --max-key-bpm %g)\n", o.split.c_str(),
                   p.coarse_pairs == 0 ? "on a coarser grid" : "on every beat", o.max_key_bpm);
    else
      std::fprintf(stderr,
                   "calibrate: coarse beat pulse depth %.4f: BC - chance %.4f (%.4f without a pulse) on the %zu pairs "
                   "above %g BPM, target %.4f (the %zu pairs keyed on every beat)%s\n",
                   file.config.energy.coarse_pulse_depth, p.margin, p.margin0, p.coarse_pairs, o.max_key_bpm,
                   p.target, p.every_pairs,
                   p.margin < p.target ? "; the target not met at the largest depth, 0.9, kept" : "");
  }
  file.config.validate(o.output);
  df::model::write_model_file(o.output, file);
  std::fprintf(stderr, "calibrate: -> %s\n", o.output.c_str());
}

void setup_calibrate(CLI::App& app) {
  auto o = std::make_shared<CalibrateOptions>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate", "Fit a two-stage model's energy calibration (its key poses' amplitude) on a prepared dataset");
  cmd->add_option("--data", o->data, "Prepared dataset (.dfdata, from `prepare`)")->required();
  cmd->add_option("--model", o->model, "Two-stage model file (.dfm)")->required();
  cmd->add_option("-o,--output", o->output, "Output model file: the model with the calibration")->required();
  cmd->add_option("--split", o->split, "The pairs to fit on (default train)");
  cmd->add_option("--seed", o->seed, "Seed of stage 1's noise (default 1)");
  cmd->add_option("--max-gain", o->max_gain, "Largest gain (and 1 / smallest) generation may apply (default 2)");
  cmd->add_option("--offset-gain", o->offset_gain,
                  "Scale of stage 2's inner-knot offsets about the labels' mean (0: the fitted ratio of the labels' "
                  "size to the predictions'; default 1: as predicted, docs/MODEL.md \"Energy calibration\")")
      ->check(CLI::Number);
  cmd->add_option("--coarse-offset-gain", o->coarse_offset_gain,
                  "The same for the segments of a coarser key grid (generate's every k-th beat above --max-key-bpm; "
                  "default 0: fitted so that the pairs above --max-key-bpm, keyed as generate keys them, move as their "
                  "dancers; 1 where no pair is)")
      ->check(CLI::Number);
  char max_key_bpm[32];
  std::snprintf(max_key_bpm, sizeof max_key_bpm, "%g", o->max_key_bpm);
  cmd->add_option("--max-key-bpm", o->max_key_bpm,
                  std::string("The tempo above which generate keys a song on every k-th beat (its --max-key-bpm, "
                              "default ") +
                      max_key_bpm + "): the pairs the coarse offset gain and beat pulse are fitted on (unused when both are given)");
  cmd->add_option("--coarse-pulse-depth", o->coarse_pulse_depth,
                  "The beat pulse generate plays a coarse key grid's dance on, in [0, 0.9] (default -1: fitted so that "
                  "the pairs above --max-key-bpm are as far above chance in beat consistency as the pairs keyed on "
                  "every beat; 0 where they are without one; docs/MODEL.md \"Coarse beat pulse\")")
      ->check(CLI::Number);
  cmd->add_option("--limb-rounds", o->limb_rounds,
                  "Rounds of the limb-speed step, which scales the target key speed until the dances' limb speed "
                  "meets the dancers' on the split, and of the coarse offset gain's fit (0: key speed only, coarse "
                  "offset gain 1 unless given; default 5)");
  cmd->callback([o] { run_calibrate(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("calibrate", setup_calibrate);

// danceformer calibrate --data FILE --model M -o OUT [--split train] [--seed N] [--max-gain G]
//                       [--limb-rounds N] [--offset-gain G] [--coarse-offset-gain G]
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

namespace {

struct CalibrateOptions {
  std::string data, model, output, split = "train";
  std::uint64_t seed = 1;
  double max_gain = 2;
  int limb_rounds = 5;
  double offset_gain = 1;         // 0: fitted (fit_offset_gains)
  double coarse_offset_gain = 1;  // 0: fitted on the every-2nd-beat grids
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

// Stage 2's offset gains (config.h EnergyCalibration::offset_gain, coarse_offset_gain): stage 2
// on each pair's own key poses and segment features, as it was trained, against the pair's
// fitted curves (its labels, offsets measured from the model's base, curves/spline_offsets.h);
// the ratio of the mean absolute deviation from the train labels' mean of the labels' inner-knot
// offsets d1, d2 to the predictions', each offset in units of its labels' std so that every
// curve counts alike (the root's metres beside a finger of quaternion). A regression's prediction
// of an unpredictable part is its mean, so the ratio is the amplitude the L2 loss took away (as
// the key-speed fit is for stage 1). On every beat: the prepared beats, keys and curves. On the
// coarse grids: every 2nd beat from beat 0 and from beat 1, the keys the dancer's poses there,
// each segment's vector audio::merged_segment of its beats', the labels curves fitted to the
// dance at those keys (prepare's fit options), as the trainer's key grids. Held to
// [kMinOffsetGain, kMaxOffsetGain]; 1 for a model without label statistics.
struct OffsetFit {
  double label_sum = 0, predicted_sum = 0;  // of |offset - mean| / std
  long count = 0;
  void add(const df::model::Generator& gen, const std::vector<df::audio::StepFeatures>& per_segment,
           const std::vector<df::motion::Pose>& keys, const std::vector<double>& times,
           const std::vector<std::array<df::curves::TcbParams, df::curves::kNumCurves>>& segments, std::uint64_t seed,
           int key_every) {
    namespace model = df::model;
    const model::FeatureStats& st = gen.config().targets2;
    const auto predicted = gen.generate_curve_params(per_segment, keys, seed, true, key_every);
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
struct OffsetFits {
  OffsetFit every_beat, coarse;
};
OffsetFits fit_offset_gains(const df::model::Generator& gen, const std::vector<const df::data::PairRecord*>& pairs,
                            std::uint64_t seed, const std::string& data, bool coarse) {
  OffsetFits fits;
  if (gen.config().targets2.mean.empty()) return fits;
  for (const auto* p : pairs) {
    if (p->segments.size() != p->per_segment.size() || p->key_poses.size() != p->per_segment.size() + 1)
      throw df::input_error(data, ": pair '", p->name, "' has ", p->segments.size(), " fitted segments and ",
                            p->key_poses.size(), " key poses for ", p->per_segment.size(), " segment features");
    fits.every_beat.add(gen, p->per_segment, p->key_poses, p->beat_times_s, p->segments, seed, 1);
    if (!coarse) continue;
    for (int phase = 0; phase < 2; ++phase) {
      const std::vector<std::size_t> beats = df::data::key_grid_beats(p->beat_times_s.size(), 2, phase);
      if (beats.size() < 3) continue;
      const df::data::KeyGridPair g = df::data::key_grid_pair(*p, beats, true);
      fits.coarse.add(gen, g.per_segment, g.key_poses, g.times_s, g.segments, seed, 2);
    }
  }
  return fits;
}

// The second part of the fit (docs/MODEL.md "Energy calibration", "Limb speed"): the key-speed
// fit matches the key poses' motion, but what a user sees is the dense motion stage 2, the
// curves and the cleanup make between them, and on the train pairs that moves less than the
// dancers (smaller path ratios). Each round generates every pair's dance exactly as `evaluate`
// does (evaluate_data.h) with the calibration so far and measures r, the mean over the pairs of
// log(dancer's limb speed / the dance's); log_scale, a factor on every target key speed, then
// moves by a secant step through the last two rounds (the first round: by r, a proportional
// response), so that r reaches 0. The limb speed answers less than proportionally (stage 2's own
// motion, the gains' bound), and not at all once the gains are at their bound: the rounds stop
// when |r| < 0.01 (1 %), when the last step moved r by less than a quarter of a proportional
// response (the bound reached), or when the next step would take log_scale more than
// log(max_gain) from the key-speed fit. The round with the smallest |r| is kept.
struct LimbFit {
  double r = 0;      // log(dancers' / dances' limb speed) of the kept round
  int rounds = 0;
  std::string stop;  // why the rounds ended
};
LimbFit fit_limb_speed(df::model::ModelFile& file, const std::string& source,
                       const std::vector<const df::data::PairRecord*>& pairs, const CalibrateOptions& o) {
  std::vector<double> log_ref;
  for (const auto* p : pairs) log_ref.push_back(std::log(limb_speed_m_per_s(df::cli::reference_pair_clip(*p), p->name)));
  const double x0 = file.config.energy.log_scale, reach = std::log(o.max_gain);
  double best_x = x0, best_r = 0, prev_x = 0, prev_r = 0;
  LimbFit fit;
  fit.stop = "the rounds (--limb-rounds) ran out";
  for (int round = 1; round <= o.limb_rounds; ++round) {
    const double x = file.config.energy.log_scale;
    const df::model::Generator gen(file, source);
    double r = 0;
    for (size_t i = 0; i < pairs.size(); ++i) {
      const double v = limb_speed_m_per_s(df::cli::danceformer_pair_clip(gen, *pairs[i], o.seed), pairs[i]->name);
      if (!(v > 0)) throw df::input_error(o.data, ": pair '", pairs[i]->name, "': a generated dance that does not move");
      r += (log_ref[i] - std::log(v)) / static_cast<double>(pairs.size());
    }
    fit.rounds = round;
    std::fprintf(stderr, "calibrate: limb speed round %d: log_scale %.4f, dancers / dances = %.4f (geometric mean over %zu pairs)\n",
                 round, x, std::exp(r), pairs.size());
    if (round == 1 || std::abs(r) < std::abs(best_r)) best_x = x, best_r = r;
    if (std::abs(r) < 0.01) {
      fit.stop = "within 1 %";
      break;
    }
    // d r / d log_scale: -1 is proportional.
    const double slope = round == 1 ? -1.0 : (r - prev_r) / (x - prev_x);
    if (round > 1 && !(slope < -0.25)) {
      fit.stop = "the limb speed no longer follows the target (the gains' bound)";
      break;
    }
    const double next = std::clamp(x - r / slope, x0 - reach, x0 + reach);
    if (std::abs(next - x) < 1e-6) {
      fit.stop = "log_scale at log(max gain) from the key-speed fit";
      break;
    }
    prev_x = x, prev_r = r;
    file.config.energy.log_scale = next;
  }
  file.config.energy.log_scale = best_x;
  fit.r = best_r;
  return fit;
}

void run_calibrate(const CalibrateOptions& o) {
  if (!(o.max_gain >= 1 && o.max_gain <= 10)) throw df::usage_error("--max-gain must be in [1, 10], got ", o.max_gain);
  if (!(o.limb_rounds >= 0 && o.limb_rounds <= 10))
    throw df::usage_error("--limb-rounds must be in [0, 10], got ", o.limb_rounds);
  for (const auto& [name, g] : {std::pair{"--offset-gain", o.offset_gain}, std::pair{"--coarse-offset-gain", o.coarse_offset_gain}})
    if (g != 0 && !(g >= df::model::kMinOffsetGain && g <= df::model::kMaxOffsetGain))
      throw df::usage_error(name, " must be 0 (fitted) or in [", df::model::kMinOffsetGain, ", ",
                            df::model::kMaxOffsetGain, "], got ", g);
  df::model::ModelFile file = df::model::read_model_file(o.model);
  if (!file.config.has_stage2()) throw df::usage_error("calibrate: ", o.model, " is not a two-stage model");
  if ((o.offset_gain != 1 || o.coarse_offset_gain != 1) && file.config.targets2.mean.empty())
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
  const OffsetFits fits = fit_offset_gains(gen, fitted, o.seed, o.data, o.coarse_offset_gain == 0);
  const OffsetFit& offsets = fits.every_beat;
  file.config.energy.offset_gain = o.offset_gain > 0 ? o.offset_gain : offsets.gain();
  file.config.energy.coarse_offset_gain = o.coarse_offset_gain > 0 ? o.coarse_offset_gain : fits.coarse.gain();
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
  if (o.coarse_offset_gain == 0)
    std::fprintf(stderr,
                 "calibrate: on the every-2nd-beat grids: mean |deviation| %.6f against the labels' %.6f, ratio %.6f "
                 "(%ld offsets); coarse offset gain %.6f\n",
                 fits.coarse.predicted_mad(), fits.coarse.label_mad(), fits.coarse.ratio(), fits.coarse.count,
                 file.config.energy.coarse_offset_gain);
  if (o.limb_rounds > 0) {
    const LimbFit limb = fit_limb_speed(file, o.model, fitted, o);
    std::fprintf(stderr, "calibrate: limb speed: log_scale %.4f (the key-speed fit %+.4f), dancers / dances %.4f after %d round(s): %s\n",
                 file.config.energy.log_scale, file.config.energy.log_scale - f.log_scale, std::exp(limb.r),
                 limb.rounds, limb.stop.c_str());
    file.config.validate(o.output);
  }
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
                  "The same for the segments of a coarser key grid (generate's every k-th beat above --max-key-bpm; 0: "
                  "fitted on every pair's every-2nd-beat grids; default 1)")
      ->check(CLI::Number);
  cmd->add_option("--limb-rounds", o->limb_rounds,
                  "Rounds of the limb-speed step, which scales the target key speed until the dances' limb speed "
                  "meets the dancers' on the split (0: key speed only; default 5)");
  cmd->callback([o] { run_calibrate(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("calibrate", setup_calibrate);

// The rows of the metrics table: every metric of a generated set against its references, and
// the ground-truth row (eval/motion_metrics.h).
#include "eval/motion_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/error.h"
#include "eval/frechet.h"

namespace df::eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace


namespace {

struct SetStats {
  std::vector<ClipJoints> joints;
  std::vector<std::vector<double>> kinetic, geometric;
};

SetStats prepare(const std::vector<EvalClip>& clips, const MetricsOptions& o) {
  SetStats s;
  for (const auto& c : clips) {
    s.joints.push_back(clip_joints(c.motion, o.fps, c.name));
    s.kinetic.push_back(kinetic_features(s.joints.back(), o.kinetic_corrected));
    s.geometric.push_back(geometric_features(s.joints.back(), o.geometric_corrected));
  }
  return s;
}

// The dance-quality and physical measures of one clip: at kDanceMeasuresFps (the evaluation's
// joints when the evaluation fps is that already) and at kJerkFps for jerk25.
DanceMeasures clip_dance_measures(const EvalClip& clip, const ClipJoints& joints,
                                  const std::vector<double>& beats) {
  const ClipJoints at60 = std::abs(joints.fps - kDanceMeasuresFps) < 1e-9
                              ? ClipJoints{}
                              : clip_joints(clip.motion, kDanceMeasuresFps, clip.name);
  const ClipJoints& j60 = at60.positions_m.empty() ? joints : at60;
  const double dur = clip.motion.duration_s();
  if (std::floor(dur * kJerkFps + 1e-9) + 1 < kMinFrames) return dance_measures(j60, nullptr, beats);
  const ClipJoints at25 = clip_joints(clip.motion, kJerkFps, clip.name);
  return dance_measures(j60, &at25, beats);
}

// BC, BAS, foot skating, jerk, PVar and the dance measures of one set (joints of `clips`) with
// the beats `beats[i]`.
void fill_self_metrics(MetricsRow& row, const SetStats& s, const std::vector<EvalClip>& clips,
                       const std::vector<const std::vector<double>*>& beats,
                       const MetricsOptions& o) {
  row.pvar = position_variance(s.joints);
  std::vector<double> bc, bas, left, right;
  std::vector<DanceMeasures> dance;
  double jerk_sum = 0;
  long long jerk_n = 0;
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const ClipJoints& j = s.joints[i];
    const double duration_s = (j.num_frames() - 1) / j.fps;
    bc.push_back(beat_consistency(kinematic_beats_s(j, o.bc_speed_smoothing_s), *beats[i],
                                  o.bc_sigma_s, duration_s));
    bas.push_back(beat_align_score(j, *beats[i], o.bas_kernels_in_seconds));
    const FootSkating fs = foot_skating(j, o.foot_skating_corrected, o.foot_skating_speed_m_per_s);
    left.push_back(fs.left_ratio);
    right.push_back(fs.right_ratio);
    long long n = 0;
    const double mj = mean_jerk(j, &n);
    if (n) {
      jerk_sum += mj * static_cast<double>(n);
      jerk_n += n;
    }
    dance.push_back(clip_dance_measures(clips[i], j, *beats[i]));
  }
  row.dance = mean_dance_measures(dance);
  row.bc = mean_ignoring_nan(bc);
  row.bas = mean_ignoring_nan(bas);
  // ref: LODGE: (mean left ratio + mean right ratio) / 2.
  row.foot_skating = mean_ignoring_nan({mean_ignoring_nan(left), mean_ignoring_nan(right)});
  row.jerk = jerk_n ? jerk_sum / static_cast<double>(jerk_n) : kNaN;
}

}  // namespace

MetricsRow compute_metrics_row(const std::string& name, const std::vector<EvalClip>& generated,
                               const std::vector<EvalClip>& reference,
                               const MetricsOptions& options) {
  options.validate();
  if (generated.empty()) throw input_error("metrics '", name, "': no generated clips");
  if (generated.size() != reference.size()) {
    throw input_error("metrics '", name, "': ", generated.size(), " generated clips but ",
                      reference.size(), " reference clips (they are paired)");
  }
  const SetStats g = prepare(generated, options);
  const SetStats r = prepare(reference, options);
  MetricsRow row;
  row.name = name;

  double npss_weighted = 0, npss_weight = 0;
  GaussianAccumulator pos_g, pos_r, vel_g, vel_r;
  for (size_t i = 0; i < generated.size(); ++i) {
    FeatureSequence fg = npss_features(g.joints[i]), fr = npss_features(r.joints[i]);
    const size_t t = std::min(fg.size(), fr.size());  // pairs are cut to the shorter
    fg.resize(t);
    fr.resize(t);
    npss_accumulate(fr, fg, options.npss_complex_power, i, npss_weighted, npss_weight);
    for (const auto& v : position_features(g.joints[i])) pos_g.add(v);
    for (const auto& v : position_features(r.joints[i])) pos_r.add(v);
    for (const auto& v : velocity_features(g.joints[i])) vel_g.add(v);
    for (const auto& v : velocity_features(r.joints[i])) vel_r.add(v);
  }
  row.npss = npss_weight > 0 ? npss_weighted / npss_weight : kNaN;
  FrechetOptions fo;
  fo.eps = options.fd_eps;
  row.pfd = frechet_distance(pos_g.gaussian(), pos_r.gaussian(), fo);
  row.vfd = frechet_distance(vel_g.gaussian(), vel_r.gaussian(), fo);
  row.fid_k = standardized_fid(g.kinetic, r.kinetic, options.fd_eps);
  row.fid_g = standardized_fid(g.geometric, r.geometric, options.fd_eps);
  row.div_k = standardized_diversity(g.kinetic, r.kinetic);
  row.div_g = standardized_diversity(g.geometric, r.geometric);
  std::vector<const std::vector<double>*> beats;
  for (size_t i = 0; i < generated.size(); ++i) {
    // A generated clip without beats of its own dances to its reference's music.
    beats.push_back(generated[i].music_beats_s.empty() ? &reference[i].music_beats_s
                                                       : &generated[i].music_beats_s);
  }
  fill_self_metrics(row, g, generated, beats, options);
  return row;
}

MetricsRow compute_ground_truth_row(const std::vector<EvalClip>& reference,
                                    const MetricsOptions& options) {
  options.validate();
  if (reference.empty()) throw input_error("metrics 'ground_truth': no reference clips");
  const SetStats r = prepare(reference, options);
  MetricsRow row;
  row.name = "ground_truth";
  row.npss = row.pfd = row.vfd = row.fid_k = row.fid_g = kNaN;
  row.div_k = standardized_diversity(r.kinetic, r.kinetic);
  row.div_g = standardized_diversity(r.geometric, r.geometric);
  std::vector<const std::vector<double>*> beats;
  for (const auto& c : reference) beats.push_back(&c.music_beats_s);
  fill_self_metrics(row, r, reference, beats, options);
  return row;
}

MetricsReport evaluate_systems(const std::vector<EvalClip>& reference,
                               const std::vector<SystemClips>& systems,
                               const MetricsOptions& options) {
  options.validate();
  MetricsReport report;
  report.options = options;
  report.rows.push_back(compute_ground_truth_row(reference, options));
  for (const auto& s : systems) {
    report.rows.push_back(compute_metrics_row(s.name, s.clips, reference, options));
  }
  return report;
}

}  // namespace df::eval

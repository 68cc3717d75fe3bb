#include "train/trainer.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <optional>
#include <thread>

#include "base/error.h"
#include "base/file.h"
#include "base/log.h"
#include "curves/spline_offsets.h"
#include "nn/dantrans.h"
#include "model/formats.h"
#include "nn/torch_model.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "data/frame_data.h"
#include "data/key_grid.h"

namespace df::train {

using at::Tensor;
using data::PairFrames;
using data::pair_frame_data;

namespace {

// The Curve-to-Frames baseline's frame rate (model::curve_to_frames_features' default).
constexpr double kCurveToFramesFps = 60.0;

// ---------------------------------------------------------------- random numbers

// ref: splitmix64 (Steele, Lea, Flood 2014), the crop sampler's generator: its whole state is
// one u64, stored in checkpoints.
std::uint64_t splitmix64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t s = a ^ (b * 0xD6E8FEB86659FD93ull);
  return splitmix64(s);
}

// ---------------------------------------------------------------- data as tensors

struct Sequence {
  std::string name;
  int64_t n = 0;        // beats (Curve-to-Frames: 60 fps frames)
  Tensor f1, y1;        // [N, 53] normalised per-beat features, [N, 168] key poses
                        // (Curve-to-Frames: [N, 52] per-frame windows, [N, 168] poses)
  Tensor f2, y2;        // [N-1, 53] normalised per-segment features, [N-1, 693] curve params
                        // (undefined for Curve-to-Frames)
  int every = 1;        // keys on every `every`-th beat of the pair (TrainOptions::key_grids)
};

template <std::size_t D>
Tensor feature_tensor(const std::vector<std::array<float, D>>& v, const model::FeatureStats& st) {
  constexpr int d = static_cast<int>(D);
  Tensor t = at::empty({static_cast<int64_t>(v.size()), d}, at::kFloat);
  float* p = t.data_ptr<float>();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int k = 0; k < d; ++k) {
      const float x = v[i][static_cast<std::size_t>(k)];
      // ref: docs/DESIGN.md §3 "Feature normalisation": (x - mean) / std
      p[i * d + k] = st.mean.empty() ? x : (x - st.mean[k]) / st.std[k];
    }
  return t;
}

// The [n, 168] key-pose targets: pose_at(i) encoded in the model's frame and signs.
template <class PoseAt>
Tensor key_pose_tensor(int64_t n, PoseAt pose_at, const model::ModelConfig& cfg) {
  Tensor y = at::empty({n, model::kKeyPoseDim}, at::kFloat);
  for (int64_t i = 0; i < n; ++i) {
    const auto v = model::encode_key_pose(pose_at(i), cfg.key_pose_frame, cfg.rotation_signs);
    std::copy(v.begin(), v.end(), y.data_ptr<float>() + i * model::kKeyPoseDim);
  }
  return y;
}

// Curve-to-Frames: the pair's 60 fps frames (features recomputed from its song, frame_data.h).
Sequence make_frame_sequence(const std::string& name, const PairFrames& fr, const model::ModelConfig& cfg) {
  Sequence s;
  s.name = name;
  s.n = static_cast<int64_t>(fr.poses.size());
  s.f1 = feature_tensor(fr.features, cfg.stats1);
  s.y1 = key_pose_tensor(s.n, [&](int64_t i) -> const motion::Pose& { return fr.poses[static_cast<std::size_t>(i)]; }, cfg);
  return s;
}

motion::Pose s_pose(const motion::Pose& p, bool mirror) { return mirror ? motion::mirrored(p) : p; }

// The [m, 693] curve-parameter targets of fitted labels (line-relative offsets; measured from the
// spline through the labels' own key poses when the model's offsets are).
Tensor curve_label_tensor(curves::RawCurves labels, const model::ModelConfig& cfg) {
  if (cfg.curve_offsets == model::CurveOffsetBase::kSpline) curves::add_spline_offsets(labels, -1);
  const int64_t m = static_cast<int64_t>(labels.segments.size());
  Tensor y = at::empty({m, model::kCurveParamDim}, at::kFloat);
  float* q = y.data_ptr<float>();
  for (int64_t i = 0; i < m; ++i) {
    const auto v = model::encode_curve_params(labels.segments[static_cast<std::size_t>(i)]);
    std::copy(v.begin(), v.end(), q + i * model::kCurveParamDim);
  }
  return y;
}

// A pair as tensors; `mirror`: the mirrored dance (left and right exchanged) to the same music.
Sequence make_sequence(const data::PairRecord& r, const model::ModelConfig& cfg, bool mirror = false) {
  Sequence s;
  s.name = mirror ? r.name + " (mirrored)" : r.name;
  s.n = static_cast<int64_t>(r.key_poses.size());
  s.f1 = feature_tensor(r.per_beat, cfg.stats1);
  s.f2 = feature_tensor(r.per_segment, cfg.stats2);
  s.y1 = key_pose_tensor(s.n, [&](int64_t i) { return s_pose(r.key_poses[static_cast<std::size_t>(i)], mirror); }, cfg);
  // The fitted labels, for the mirrored dance mirrored.
  curves::RawCurves labels;
  labels.beat_times_s = r.beat_times_s;
  for (const auto& pose : r.key_poses) labels.key_poses.push_back(s_pose(pose, mirror));
  for (const auto& seg : r.segments) labels.segments.push_back(mirror ? curves::mirrored(seg) : seg);
  s.y2 = curve_label_tensor(std::move(labels), cfg);
  return s;
}

// A coarser key grid (TrainOptions::key_grids, data/key_grid.h): the key poses and per-beat
// vectors at the grid's beats, each vector's interval the time to the next key, as generate
// computes them on a grid of every k-th beat; when the grid has fitted labels (stage 2 trains on
// the grid too) also its segments, their vectors audio::merged_segment of their beats' segments
// and their labels those fitted curves, mirrored with the dance.
Sequence make_key_grid_sequence(const data::PairRecord& r, const data::KeyGridPair& g, const model::ModelConfig& cfg,
                                bool mirror, int k, int phase) {
  // Song-scoped vectors stay standardised over every beat of the pair (scope_features), where
  // generate standardises over the grid's own keys: the two differ by the beats' accents (the
  // downbeats of one phase). Standardising over the grid's keys instead was trained and measured
  // on val: NPSS 665 against 528, PFD 0.616 against 0.554 (docs/TRAINING.md "Recipe", key grids).
  Sequence s;
  s.every = k;
  s.name = r.name + " (every " + std::to_string(k) + ", from beat " + std::to_string(phase) + (mirror ? ", mirrored)" : ")");
  s.n = static_cast<int64_t>(g.times_s.size());
  s.f1 = feature_tensor(g.per_beat, cfg.stats1);
  s.y1 = key_pose_tensor(s.n, [&](int64_t i) { return s_pose(g.key_poses[static_cast<std::size_t>(i)], mirror); }, cfg);
  if (g.segments.empty()) return s;
  s.f2 = feature_tensor(g.per_segment, cfg.stats2);
  curves::RawCurves labels;
  labels.beat_times_s = g.times_s;
  for (const auto& pose : g.key_poses) labels.key_poses.push_back(s_pose(pose, mirror));
  for (const auto& seg : g.segments) labels.segments.push_back(mirror ? curves::mirrored(seg) : seg);
  s.y2 = curve_label_tensor(std::move(labels), cfg);
  return s;
}

// ---------------------------------------------------------------- target normalisation

// Per-dimension mean / std of the stacked targets, std floored so that dimensions the data
// hardly moves (joints the retargeting keeps at identity, fitted parameters at their neutral
// value) are not blown up into noise: key poses 1 cm / 0.01, curve offsets d1 / d2 1 mm, other
// curve parameters 0.01.
model::FeatureStats target_stats(const std::vector<Tensor>& ys, bool curves) {
  const Tensor all = at::cat(ys).to(at::kDouble);
  const Tensor mean = all.mean(0), sd = all.std(0, /*unbiased=*/false);
  model::FeatureStats st;
  const int64_t d = all.size(1);
  for (int64_t k = 0; k < d; ++k) {
    const int p = static_cast<int>(k % model::kParamsPerCurve);
    const double floor = curves ? ((p == 4 || p == 6) ? 1e-3 : 1e-2) : 1e-2;
    st.mean.push_back(static_cast<float>(mean[k].item<double>()));
    st.std.push_back(static_cast<float>(std::max(sd[k].item<double>(), floor)));
  }
  return st;
}

Tensor stats_tensor(const std::vector<float>& v) {
  return at::tensor(at::ArrayRef<float>(v.data(), v.size())).reshape({1, -1});
}

// (y - mean) / std in place, for every sequence's y1 (stats1) / y2 (stats2).
void normalise_targets(std::vector<Sequence>& seqs, const model::FeatureStats& t1, const model::FeatureStats& t2) {
  for (auto& s : seqs) {
    if (!t1.mean.empty()) s.y1 = (s.y1 - stats_tensor(t1.mean)) / stats_tensor(t1.std);
    if (!t2.mean.empty() && s.y2.defined()) s.y2 = (s.y2 - stats_tensor(t2.mean)) / stats_tensor(t2.std);
  }
}

// The scale back to the targets' units (the std per dimension, [1, dim]), ones when raw.
struct TargetScale {
  Tensor s1, s2;
  static TargetScale of(const model::ModelConfig& c) {
    TargetScale t;
    t.s1 = c.targets1.std.empty() ? at::ones({1, c.stage1.output_dim()}) : stats_tensor(c.targets1.std);
    if (c.has_stage2())
      t.s2 = c.targets2.std.empty() ? at::ones({1, c.stage2.output_dim()}) : stats_tensor(c.targets2.std);
    return t;
  }
};

// The network in training mode; with `frozen` its BatchNorm layers stay in eval mode, so they
// normalise with their running statistics (never updated: the initial 0 / 1, i.e. an affine
// layer) in training exactly as in generation (TrainOptions::freeze_batchnorm).
template <typename Net>
void freeze_batchnorm(Net& net, bool frozen) {
  net.train();
  if (!frozen) return;
  for (const auto& child : net.modules(/*include_self=*/false))
    if (dynamic_cast<nn::JointBatchNormImpl*>(child.get())) child->eval();
}

// TrainOptions::lambda_motion: pred, history, target [B, T, D]; steps 1 .. T-1; history[:, t]
// is the pose the change of step t + 1 starts from.
Tensor motion_loss(const Tensor& pred, const Tensor& history, const Tensor& target) {
  const int64_t n = target.size(1) - 1;
  const Tensor predicted = (pred.narrow(1, 1, n) - history.narrow(1, 0, n)).abs().mean(1);  // [B, D]
  const Tensor real = (target.narrow(1, 1, n) - target.narrow(1, 0, n)).abs().mean(1);
  // Relative to the batch's typical change per dimension: a change is small next to a
  // dimension's whole range (the root travels metres, a beat moves it centimetres), and the
  // loss must weigh a statue the same in every dimension. 0.01 keeps still dimensions quiet.
  const Tensor scale = real.mean(0, /*keepdim=*/true).detach() + 0.01;
  return ((predicted - real) / scale).pow(2).mean();
}

// TrainOptions::lambda_offsets: pred, target [B, T, 693] in normalised units (mean 0 per
// dimension over the train labels); the offsets d1, d2 of every curve (config.h layout). `use`
// [B]: the crops it is measured on (1) or not (0); the mean over those (0 when none is).
Tensor offsets_loss(const Tensor& pred, const Tensor& target, const Tensor& use) {
  const std::vector<int64_t> idx(model::kOffsetParamIndices.begin(), model::kOffsetParamIndices.end());
  const Tensor i = at::tensor(idx, at::kLong);
  const Tensor predicted = pred.index_select(2, i).abs().mean(1);  // [B, 198]
  const Tensor real = target.index_select(2, i).abs().mean(1);
  // As motion_loss, relative to the batch's typical size of each offset; 0.1 (a tenth of the
  // labels' std) keeps the offsets that the labels hardly use (a joint that stays on its spline)
  // from dominating the mean: with 0.01 the first steps' loss was ~850 against L2's ~1.
  const Tensor scale = (real * use.unsqueeze(1)).sum(0, /*keepdim=*/true).detach() / use.sum().clamp_min(1) + 0.1;
  return (((predicted - real) / scale).pow(2).mean(1) * use).sum() / use.sum().clamp_min(1);
}

// Mean joint displacement (metres) between consecutive key poses of raw [N, 168] key-pose
// vectors, on the pelvis-relative joint positions (joints 1..23) with the heading removed, as
// ../shared/tools/dance_check.py measures "beat" (heading = atan2 of forward = left x up,
// left = L_Hip - R_Hip; eval/dance_measures.h heading_free_positions).
double beat_displacement_m(const Tensor& y_raw) {
  if (y_raw.size(0) < 2) return 0;
  const Tensor pos = y_raw.reshape({y_raw.size(0), model::kNumJoints, model::kKeyPosePerJoint})
                         .narrow(1, 1, model::kNumJoints - 1)
                         .narrow(2, 0, 3)
                         .to(at::kDouble);                 // [N, 23, 3], joint j at row j - 1
  const Tensor left = pos.select(1, 0) - pos.select(1, 1);  // L_Hip - R_Hip
  const Tensor th = at::atan2(-left.select(1, 2), left.select(1, 0)).unsqueeze(1);
  const Tensor c = at::cos(-th), s = at::sin(-th);
  const Tensor x = pos.select(2, 0), z = pos.select(2, 2);
  const Tensor rel = at::stack({c * x + s * z, pos.select(2, 1), -s * x + c * z}, 2);
  return (rel.narrow(0, 1, rel.size(0) - 1) - rel.narrow(0, 0, rel.size(0) - 1)).norm(2, -1).mean().item<double>();
}

void check_pair(const data::PairRecord& r, const std::string& src) {
  const std::size_t n = r.key_poses.size();
  if (r.per_beat.size() != n || r.per_segment.size() + 1 != n || r.segments.size() + 1 != n)
    throw input_error(src, ": pair '", r.name, "' has ", n, " key poses, ", r.per_beat.size(), " per-beat and ",
                      r.per_segment.size(), " per-segment features, ", r.segments.size(),
                      " curve segments (needs N, N, N-1, N-1)");
}

// A crop: pair index, first beat, noise seed.
struct Crop {
  int pair;
  int64_t start;
  std::uint64_t z_seed;
};

struct Batch {
  Tensor f1, y1, z1, f2, y2, kp, z2;
  Tensor coarse;  // [B] 1 for a crop of a coarser key grid (Sequence::every > 1), else 0
};

Batch make_batch(const std::vector<Sequence>& seqs, const std::vector<Crop>& crops, int64_t t,
                 const model::ModelConfig& cfg) {
  std::vector<Tensor> f1, y1, f2, y2, kp, z1, z2;
  std::vector<float> coarse;
  for (const auto& c : crops) {
    const Sequence& s = seqs[static_cast<std::size_t>(c.pair)];
    f1.push_back(s.f1.narrow(0, c.start, t));
    y1.push_back(s.y1.narrow(0, c.start, t));
    z1.push_back(nn::noise_for_seed(c.z_seed, cfg.stage1.noise_dim));
    if (!s.f2.defined()) continue;  // Curve-to-Frames (and stage 1's grids without stage 2): one network
    coarse.push_back(s.every > 1 ? 1.0f : 0.0f);
    f2.push_back(s.f2.narrow(0, c.start, t));
    y2.push_back(s.y2.narrow(0, c.start, t));
    kp.push_back(s.y1.narrow(0, c.start, t + 1));
    z2.push_back(nn::noise_for_seed(model::stage2_seed(c.z_seed), cfg.stage2.noise_dim));
  }
  if (f2.empty()) return {at::stack(f1), at::stack(y1), at::cat(z1), {}, {}, {}, {}, {}};
  return {at::stack(f1), at::stack(y1), at::cat(z1), at::stack(f2), at::stack(y2), at::stack(kp), at::cat(z2),
          at::tensor(coarse, at::kFloat)};
}

// Uniform over all (pair, start) windows of the train split.
class CropSampler {
 public:
  CropSampler(const std::vector<Sequence>& seqs, int64_t t) {
    int64_t total = 0;
    for (const auto& s : seqs) {
      total += std::max<int64_t>(0, s.n - t);  // starts 0 .. N - t - 1 (stage 2 needs t + 1 poses)
      cum_.push_back(total);
    }
  }
  int64_t windows() const { return cum_.empty() ? 0 : cum_.back(); }
  std::vector<Crop> draw(int count, std::uint64_t& state) const {
    std::vector<Crop> out;
    for (int i = 0; i < count; ++i) {
      const auto r = static_cast<int64_t>(splitmix64(state) % static_cast<std::uint64_t>(windows()));
      const auto it = std::upper_bound(cum_.begin(), cum_.end(), r);
      const int pair = static_cast<int>(it - cum_.begin());
      const int64_t before = pair == 0 ? 0 : cum_[static_cast<std::size_t>(pair) - 1];
      out.push_back({pair, r - before, splitmix64(state)});
    }
    return out;
  }

 private:
  std::vector<int64_t> cum_;
};

// ---------------------------------------------------------------- options <-> JSON

}  // namespace

std::string to_string(Stages s) {
  switch (s) {
    case Stages::kFirst: return "1";
    case Stages::kSecond: return "2";
    case Stages::kBoth: return "both";
  }
  return "?";
}

Stages stages_from_string(const std::string& s) {
  for (Stages v : {Stages::kFirst, Stages::kSecond, Stages::kBoth})
    if (to_string(v) == s) return v;
  throw usage_error("--stage must be 1, 2 or both (got '", s, "')");
}

namespace {

nlohmann::json options_json(const TrainOptions& o, int64_t steps) {
  return {{"size", o.size}, {"variant", o.variant}, {"attention", o.attention}, {"stage", to_string(o.stage)},
          {"steps", steps}, {"seed", std::to_string(o.seed)}, {"batch", o.batch}, {"crop", o.crop},
          {"lr", o.lr}, {"lambda_adv", o.lambda_adv}, {"checkpoint_every", o.checkpoint_every},
          {"val_every", o.val_every}, {"log_every", o.log_every}, {"free_running_val", o.free_running_val},
          {"normalize_targets", o.normalize_targets}, {"mirror", o.mirror}, {"sampled_passes", o.sampled_passes},
          {"sampled_max", o.sampled_max}, {"lambda_motion", o.lambda_motion}, {"lambda_offsets", o.lambda_offsets},
          {"offsets_coarse_only", o.offsets_coarse_only},
          {"stage1_feedback", o.stage1_feedback}, {"heading_key_poses", o.heading_key_poses},
          {"spline_offsets", o.spline_offsets}, {"freeze_batchnorm", o.freeze_batchnorm},
          {"song_features", o.song_features}, {"key_grids", o.key_grids}};
}

// The settings that shape the run's mathematics come from the checkpoint.
void apply_options_json(TrainOptions& o, int64_t& steps, const nlohmann::json& j) {
  o.size = j.at("size");
  o.variant = j.at("variant");
  o.attention = j.at("attention");
  o.stage = stages_from_string(j.at("stage"));
  steps = j.at("steps");
  o.seed = std::stoull(j.at("seed").get<std::string>());
  o.batch = j.at("batch");
  o.crop = j.at("crop");
  o.lr = j.at("lr");
  o.lambda_adv = j.at("lambda_adv");
  // Runs from before the recipe had these: teacher forcing on raw targets, no mirroring.
  o.normalize_targets = j.value("normalize_targets", false);
  o.mirror = j.value("mirror", false);
  o.sampled_passes = j.value("sampled_passes", 0);
  o.sampled_max = j.value("sampled_max", 0.0);
  o.lambda_motion = j.value("lambda_motion", 0.0);
  o.lambda_offsets = j.value("lambda_offsets", 0.0);
  o.offsets_coarse_only = j.value("offsets_coarse_only", false);
  o.stage1_feedback = j.value("stage1_feedback", true);
  o.heading_key_poses = j.value("heading_key_poses", false);
  o.spline_offsets = j.value("spline_offsets", false);
  o.freeze_batchnorm = j.value("freeze_batchnorm", false);
  o.song_features = j.value("song_features", false);
  o.key_grids = j.value("key_grids", 1);
}

nlohmann::json val_json(int64_t step, const ValLosses& v) {
  return {{"step", step}, {"l2_stage1", v.l2_stage1}, {"l2_stage2", v.l2_stage2},
          {"free_l2_stage1", v.free_l2_stage1}, {"free_l2_stage2", v.free_l2_stage2},
          {"free_beat_disp_m", v.free_beat_disp_m}, {"data_beat_disp_m", v.data_beat_disp_m}};
}

// ---------------------------------------------------------------- validation and baselines

struct ValWindow {
  int pair;
  int64_t start;
};

std::vector<ValWindow> val_windows(const std::vector<Sequence>& seqs, int64_t t) {
  std::vector<ValWindow> w;
  for (std::size_t i = 0; i < seqs.size(); ++i)
    for (int64_t s = 0; s + t + 1 <= seqs[i].n; s += t) w.push_back({static_cast<int>(i), s});
  return w;
}

// Squared error in the targets' units: (a - b) x scale, scale [1, dim] (TargetScale).
double sq_sum(const Tensor& a, const Tensor& b, const Tensor& scale) {
  return ((a - b) * scale).pow(2).sum().item<double>();
}

ValLosses validate(nn::Model& m, const std::vector<Sequence>& val, int64_t t, bool stage1_on,
                   bool stage2_on, bool free_running) {
  const TargetScale sc = TargetScale::of(m.config);
  const Tensor mean1 = m.config.targets1.mean.empty() ? at::zeros({1, m.config.stage1.output_dim()})
                                                      : stats_tensor(m.config.targets1.mean);
  at::NoGradGuard ng;
  const bool two = static_cast<bool>(m.stage2);  // false for Curve-to-Frames
  stage2_on = stage2_on && two;
  m.stage1->eval();
  if (two) m.stage2->eval();
  ValLosses v;
  const auto wins = val_windows(val, t);
  double s1 = 0, s2 = 0;
  int64_t n1 = 0, n2 = 0;
  for (std::size_t a = 0; a < wins.size(); a += 16) {
    std::vector<Crop> crops;
    for (std::size_t i = a; i < std::min(wins.size(), a + 16); ++i)
      crops.push_back({wins[i].pair, wins[i].start, 12345 + i});
    const Batch b = make_batch(val, crops, t, m.config);
    const Tensor h1 = m.config.stage1.feedback ? nn::shift_right(b.y1) : at::zeros_like(b.y1);
    const Tensor p1 = m.stage1->forward(b.f1, m.stage1->decoder_input(h1), b.z1);
    s1 += sq_sum(p1, b.y1, sc.s1);
    n1 += b.y1.numel();
    if (!two) continue;
    const Tensor p2 = m.stage2->forward(b.f2, m.stage2->decoder_input(nn::shift_right(b.y2), b.kp), b.z2);
    s2 += sq_sum(p2, b.y2, sc.s2);
    n2 += b.y2.numel();
  }
  v.l2_stage1 = n1 ? s1 / static_cast<double>(n1) : 0;
  v.l2_stage2 = n2 ? s2 / static_cast<double>(n2) : 0;
  v.steps1 = v.steps2 = static_cast<int64_t>(wins.size()) * t;
  if (free_running) {
    // The whole song autoregressively (what `generate` does), scored on the same steps.
    double g1 = 0, g2 = 0, disp = 0, disp_data = 0;
    int n_disp = 0;
    const bool key_poses = m.config.kind == model::ModelKind::kDanceformer;
    for (std::size_t i = 0; i < val.size(); ++i) {
      const Sequence& s = val[i];
      const int64_t covered = (s.n - 1) / t * t;
      if (covered == 0) continue;
      if (stage1_on) {
        const Tensor z = nn::noise_for_seed(777 + i, m.config.stage1.noise_dim);
        const Tensor g = m.stage1->generate(s.f1.unsqueeze(0), z);
        g1 += sq_sum(g[0].narrow(0, 0, covered), s.y1.narrow(0, 0, covered), sc.s1);
        if (key_poses) {
          disp += beat_displacement_m(g[0] * sc.s1 + mean1);
          disp_data += beat_displacement_m(s.y1 * sc.s1 + mean1);
          ++n_disp;
        }
      }
      if (stage2_on) {
        const Tensor z = nn::noise_for_seed(778 + i, m.config.stage2.noise_dim);
        const Tensor g = m.stage2->generate(s.f2.unsqueeze(0), z, s.y1.unsqueeze(0));
        g2 += sq_sum(g[0].narrow(0, 0, covered), s.y2.narrow(0, 0, covered), sc.s2);
      }
    }
    if (n_disp) {
      v.free_beat_disp_m = disp / n_disp;
      v.data_beat_disp_m = disp_data / n_disp;
    }
    if (stage1_on && n1) v.free_l2_stage1 = g1 / static_cast<double>(n1);
    if (stage2_on && n2) v.free_l2_stage2 = g2 / static_cast<double>(n2);
  }
  m.stage1->train();
  if (two) m.stage2->train();
  return v;
}

// Mean-pose and nearest-music baselines on the validation windows. The nearest-music
// candidates are the train windows every `stride` steps (2 beats; Curve-to-Frames: 60 frames,
// 1 s, about 2 beats, which keeps the search over the 60 fps sequences affordable).
// Without stage 2 (Curve-to-Frames) its figures are 0.
Baselines baselines(const std::vector<Sequence>& train, const std::vector<Sequence>& val, int64_t t,
                    int64_t stride, const TargetScale& sc) {
  at::NoGradGuard ng;
  Baselines b;
  const auto wins = val_windows(val, t);
  if (wins.empty() || train.empty()) return b;
  const bool two = train.front().f2.defined();
  std::vector<Tensor> ty1, ty2;
  for (const auto& s : train) {
    ty1.push_back(s.y1);
    if (two && s.y2.defined()) ty2.push_back(s.y2);
  }
  const Tensor mean1 = at::cat(ty1).mean(0), mean2 = two ? at::cat(ty2).mean(0) : Tensor();
  // Train windows every `stride` steps: the candidates for "nearest in music features".
  std::vector<Tensor> cf1, cf2, cy1, cy2;
  for (const auto& s : train)
    for (int64_t a = 0; a + t + 1 <= s.n; a += stride) {
      cf1.push_back(s.f1.narrow(0, a, t).reshape({-1}));
      cy1.push_back(s.y1.narrow(0, a, t));
      if (!two || !s.f2.defined()) continue;
      cf2.push_back(s.f2.narrow(0, a, t).reshape({-1}));
      cy2.push_back(s.y2.narrow(0, a, t));
    }
  const Tensor C1 = at::stack(cf1), C2 = two ? at::stack(cf2) : Tensor();
  double m1 = 0, m2 = 0, k1 = 0, k2 = 0;
  int64_t n1 = 0, n2 = 0;
  for (const auto& w : wins) {
    const Sequence& s = val[static_cast<std::size_t>(w.pair)];
    const Tensor f1 = s.f1.narrow(0, w.start, t).reshape({1, -1});
    const Tensor y1 = s.y1.narrow(0, w.start, t);
    m1 += sq_sum(mean1.expand_as(y1), y1, sc.s1);
    const int64_t j1 = (C1 - f1).pow(2).sum(1).argmin().item<int64_t>();
    k1 += sq_sum(cy1[static_cast<std::size_t>(j1)], y1, sc.s1);
    n1 += y1.numel();
    if (!two) continue;
    const Tensor f2 = s.f2.narrow(0, w.start, t).reshape({1, -1});
    const Tensor y2 = s.y2.narrow(0, w.start, t);
    m2 += sq_sum(mean2.expand_as(y2), y2, sc.s2);
    const int64_t j2 = (C2 - f2).pow(2).sum(1).argmin().item<int64_t>();
    k2 += sq_sum(cy2[static_cast<std::size_t>(j2)], y2, sc.s2);
    n2 += y2.numel();
  }
  const double d2 = std::max<int64_t>(1, n2);
  b.mean_pose = {m1 / n1, m2 / d2, m1 / n1, m2 / d2, n1 / model::kKeyPoseDim, n2 / model::kCurveParamDim};
  b.nearest = {k1 / n1, k2 / d2, k1 / n1, k2 / d2, n1 / model::kKeyPoseDim, n2 / model::kCurveParamDim};
  return b;
}

// ---------------------------------------------------------------- helpers

std::vector<Tensor> params_of(std::initializer_list<const torch::nn::Module*> mods) {
  std::vector<Tensor> v;
  for (const auto* m : mods)
    if (m)
      for (const auto& p : m->parameters()) v.push_back(p);
  return v;
}

std::vector<Tensor> grads_of(const std::vector<Tensor>& params) {
  std::vector<Tensor> g;
  for (auto p : params) {
    if (!p.grad().defined()) p.mutable_grad() = at::zeros_like(p);
    g.push_back(p.grad());
  }
  return g;
}

void set_lr(torch::optim::Adam& opt, double lr) {
  for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char b[32];
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else
    std::snprintf(b, sizeof b, "%ldm%02lds", t / 60, t % 60);
  return b;
}

class RunLog {
 public:
  RunLog(const std::filesystem::path& path, bool active, std::function<void(const std::string&)> sink)
      : active_(active), sink_(std::move(sink)) {
    if (active_) {
      f_.open(path, std::ios::app);
      if (!f_) throw output_error(path.string(), ": cannot open the training log for writing");
    }
  }
  void line(const std::string& s) {
    if (!active_) return;
    f_ << s << '\n';
    f_.flush();
    if (sink_) sink_(s);
  }

 private:
  bool active_;
  std::ofstream f_;
  std::function<void(const std::string&)> sink_;
};

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

std::string val_text(const ValLosses& v) {
  std::string s = "l2_1 " + fmt("%.6f", v.l2_stage1) + " l2_2 " + fmt("%.6f", v.l2_stage2);
  if (v.free_l2_stage1 >= 0) s += " free_l2_1 " + fmt("%.6f", v.free_l2_stage1);
  if (v.free_l2_stage2 >= 0) s += " free_l2_2 " + fmt("%.6f", v.free_l2_stage2);
  if (v.free_beat_disp_m >= 0)
    s += " free_beat_disp " + fmt("%.4f", v.free_beat_disp_m) + " m (data " + fmt("%.4f", v.data_beat_disp_m) + " m)";
  return s;
}

}  // namespace

double sampled_probability(const TrainOptions& o, int64_t step, int64_t steps) {
  if (o.sampled_passes <= 0 || steps <= 0) return 0;
  return o.sampled_max * std::min(1.0, 2.0 * static_cast<double>(step) / static_cast<double>(steps));
}

double learning_rate(double base_lr, int64_t step, int64_t steps) {
  // ref: paper "Implementation Details": 2e-4, 2e-5 after 100k, 2e-6 after 200k of 300k steps.
  if (steps <= 0) return base_lr;
  const int64_t drops = std::min<int64_t>(2, 3 * step / steps);
  return base_lr * std::pow(0.1, static_cast<double>(drops));
}

namespace {
// Per-dimension mean / std over every vector of `all` (see compute_feature_stats).
template <std::size_t D>
void vector_stats(const std::vector<const std::vector<std::array<float, D>>*>& all, model::FeatureStats& st) {
    const int d = static_cast<int>(D);
    std::vector<double> sum(d, 0), sq(d, 0), mag(d, 0);
    double n = 0;
    for (const auto* v : all)
      for (const auto& f : *v) {
        for (int k = 0; k < d; ++k) {
          sum[k] += f[k];
          sq[k] += static_cast<double>(f[k]) * f[k];
          mag[k] += std::abs(f[k]);
        }
        n += 1;
      }
    st.mean.assign(d, 0);
    st.std.assign(d, 1);
    for (int k = 0; k < d; ++k) {
      const double mu = sum[k] / n;
      const double var = std::max(0.0, sq[k] / n - mu * mu);
      st.mean[k] = static_cast<float>(mu);
      st.std[k] = static_cast<float>(model::floored_feature_std(var, mag[k] / n));
    }
}
}  // namespace

void compute_feature_stats(const data::Dataset& ds, model::FeatureStats& stats1, model::FeatureStats& stats2) {
  std::vector<const std::vector<audio::StepFeatures>*> b, s;
  for (const auto& p : ds.pairs)
    if (p.split == "train") {
      b.push_back(&p.per_beat);
      s.push_back(&p.per_segment);
    }
  if (b.empty()) throw input_error("dataset: no pairs in the train split (prepare it with --split)");
  vector_stats(b, stats1);
  vector_stats(s, stats2);
}

void compute_frame_stats(const std::vector<const std::vector<model::FrameFeatures>*>& train_frames,
                         model::FeatureStats& stats) {
  if (train_frames.empty()) throw input_error("dataset: no pairs in the train split (prepare it with --split)");
  vector_stats(train_frames, stats);
}

namespace {

// Intra-op threads: --threads, else the host's hardware threads shared by its processes.
void set_threads(const TrainOptions& o, int world) {
  int threads = o.threads;
  if (threads <= 0) {
    const char* lw = std::getenv("LOCAL_WORLD_SIZE");
    const int local = lw && *lw ? std::max(1, std::atoi(lw)) : world;
    threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / local);
  }
  at::set_num_threads(threads);
}

// --resume: the newest checkpoint in the folder that verifies (none: a fresh run).
std::optional<LoadedCheckpoint> resume_checkpoint(const TrainOptions& o, RunLog& log, TrainResult& res) {
  std::optional<LoadedCheckpoint> ck;
  if (!o.resume) return ck;
  for (const auto& p : list_checkpoints(o.out_dir)) {
    try {
      ck.emplace(load_checkpoint(p));
      res.resumed_from = p.string();
      break;
    } catch (const df::Error& e) {
      log.line(std::string("refused checkpoint: ") + e.what());
    }
  }
  if (!ck && !list_checkpoints(o.out_dir).empty())
    throw model_error(o.out_dir.string(), ": no checkpoint in the folder verifies; cannot resume");
  if (!ck) log.line("resume: no checkpoint in " + o.out_dir.string() + ", starting a fresh run");
  return ck;
}

// What the options, the checkpoint and the config file decide together.
struct RunPlan {
  int64_t steps = 0;
  bool c2f = false;       // Curve-to-Frames: one network, crops of frames
  bool on1 = true, on2 = true;  // which stages' losses are trained
  std::optional<model::ModelConfig> file_cfg;  // --config of a fresh run
};

RunPlan plan_run(TrainOptions& o, const std::optional<LoadedCheckpoint>& ck, int world, RunLog& log) {
  RunPlan plan;
  plan.steps = o.steps;
  if (ck) {
    int64_t stored = 0;
    const nlohmann::json given = options_json(o, o.steps);
    apply_options_json(o, stored, nlohmann::json::parse(ck->state.options_json));
    // Say where the checkpoint's settings differ from this command line's, given or default (a
    // resumed run keeps its mathematics: `--key-grids 2` on a run started with 1 would otherwise
    // pass unnoticed). --config and --dropout act on a fresh run only and are not compared.
    const nlohmann::json kept = options_json(o, o.steps);
    std::string replaced;
    for (const auto& [key, value] : kept.items())
      if (key != "steps" && given.contains(key) && given[key] != value)
        replaced += (replaced.empty() ? "" : ", ") + key + " " + value.dump() + " (here " + given[key].dump() + ")";
    if (!replaced.empty())
      log.line("resume: the checkpoint's settings are kept where this command line's (flags or defaults) differ: " +
               replaced);
    if (plan.steps <= 0) plan.steps = stored;
    if (plan.steps != stored)
      log.line("resume: --steps " + std::to_string(plan.steps) + " replaces " + std::to_string(stored) +
               " (the lr schedule rescales)");
  }
  if (plan.steps <= 0) plan.steps = 3000;
  // Curve-to-Frames (--variant curve_to_frames, or a config of kind curve_to_frames): one
  // network from the 60 fps per-frame music windows to the 60 fps poses, trained with the same
  // losses as stage 1 (L2 + lambda_adv x adversarial); --crop counts frames.
  if (!ck && !o.config_file.empty())
    plan.file_cfg = model::model_config_from_json_text(read_file_text(o.config_file), o.config_file.string());
  if (plan.file_cfg && plan.file_cfg->kind == model::ModelKind::kCurveToFrames) o.variant = "curve_to_frames";
  plan.c2f = ck ? ck->model.config.kind == model::ModelKind::kCurveToFrames : o.variant == "curve_to_frames";
  if (plan.c2f) {
    if (o.stage == Stages::kSecond) throw usage_error("--variant curve_to_frames has one network: --stage 2 does not apply");
    o.stage = Stages::kFirst;
  }
  if (o.batch < 1 || o.batch % world != 0)
    throw usage_error("--batch ", o.batch, " must be a positive multiple of WORLD_SIZE ", world);
  if (o.crop < 2) throw usage_error("--crop must be at least 2 beats");
  plan.on1 = o.stage != Stages::kSecond;
  plan.on2 = o.stage != Stages::kFirst;
  return plan;
}

using FramesOfPairs = std::vector<std::pair<const data::PairRecord*, PairFrames>>;

// The run's feature scope (config.h FeatureScope): a resumed run's model's, a --config file's,
// else the options'.
model::FeatureScope run_feature_scope(const TrainOptions& o, const RunPlan& plan, const std::optional<LoadedCheckpoint>& ck) {
  if (ck) return ck->model.config.feature_scope;
  if (plan.file_cfg) return plan.file_cfg->feature_scope;
  return o.song_features ? model::FeatureScope::kSong : model::FeatureScope::kDataset;
}

// Song-scoped features: every pair's per-beat and per-segment vectors (Curve-to-Frames: its frame
// windows) standardised over the pair's song in place, as the generator standardises a song's,
// before the train split's statistics are computed on them.
void scope_features(data::Dataset& ds, FramesOfPairs& frames, model::FeatureScope scope) {
  if (scope != model::FeatureScope::kSong) return;
  auto over_song = [](auto& v) {
    if (v.empty()) return;
    const int dim = static_cast<int>(v.front().size());
    model::standardise_over_song(v.front().data(), static_cast<std::int64_t>(v.size()), dim,
                                 model::kSongStandardisedStepDims);
  };
  for (auto& p : ds.pairs) {
    over_song(p.per_beat);
    over_song(p.per_segment);
  }
  for (auto& f : frames) over_song(f.second.features);
}

// Curve-to-Frames: every train / val pair's 60 fps frames, from its song (frame_data.h).
FramesOfPairs frames_of_pairs(const data::Dataset& ds, RunLog& log) {
  FramesOfPairs frames;
  const auto f0 = std::chrono::steady_clock::now();
  for (const auto& p : ds.pairs)
    if (p.split == "train" || p.split == "val") frames.emplace_back(&p, pair_frame_data(p, kCurveToFramesFps));
  log.line("curve_to_frames: per-frame music windows of " + std::to_string(frames.size()) + " pairs at " +
           fmt("%g", kCurveToFramesFps) + " fps from their songs in " +
           fmt("%.1f", std::chrono::duration<double>(std::chrono::steady_clock::now() - f0).count()) + " s");
  return frames;
}

// A fresh run's model: the config (--config, else --size / --variant / --attention) with the
// input statistics of the train split, random-initialised on --seed.
nn::Model fresh_model(const TrainOptions& o, const RunPlan& plan, const data::Dataset& ds, const FramesOfPairs& frames) {
  model::ModelConfig cfg;
  if (plan.file_cfg) {
    cfg = *plan.file_cfg;
  } else if (plan.c2f) {
    cfg = model::default_model_config(o.size);
    cfg.kind = model::ModelKind::kCurveToFrames;
    cfg.stage1 = model::default_net_config(model::Task::kCurveToFrames, o.size);
    cfg.stage1.attention = model::attention_from_string(o.attention);
  } else {
    cfg = model::default_model_config(o.size);
    for (auto* n : {&cfg.stage1, &cfg.stage2}) {
      n->variant = model::variant_from_string(o.variant);
      n->attention = model::attention_from_string(o.attention);
    }
  }
  if (!plan.file_cfg) {
    cfg.stage1.feedback = o.stage1_feedback;
    cfg.key_pose_frame = o.heading_key_poses ? model::KeyPoseFrame::kHeading : model::KeyPoseFrame::kWorld;
    cfg.curve_offsets = o.spline_offsets ? model::CurveOffsetBase::kSpline : model::CurveOffsetBase::kLine;
    cfg.feature_scope = run_feature_scope(o, plan, std::nullopt);
    if (o.dropout >= 0) cfg.stage1.dropout = cfg.stage2.dropout = o.dropout;
  }
  if (plan.c2f) {
    std::vector<const std::vector<model::FrameFeatures>*> tf;
    for (const auto& [p, fr] : frames)
      if (p->split == "train") tf.push_back(&fr.features);
    compute_frame_stats(tf, cfg.stats1);
    cfg.stats2 = {};
  } else {
    compute_feature_stats(ds, cfg.stats1, cfg.stats2);
  }
  cfg.notes = "danceformer train: data " + o.data.filename().string() + " (" + ds.header.format +
              ", train split), " + std::to_string(plan.steps) + " steps, batch " + std::to_string(o.batch) +
              ", crop " + std::to_string(o.crop) + (plan.c2f ? " frames at 60 fps" : " beats") + ", seed " +
              std::to_string(o.seed) + ", stage " + to_string(o.stage);
  cfg.validate("model config");
  return nn::Model::create(cfg, true, o.seed);
}

struct Sequences {
  std::vector<Sequence> train, val;
};

// The train (and mirrored) and val sequences long enough for a crop, their targets normalised
// (a fresh run computes the target statistics on the train sequences into the model's config).
Sequences make_sequences(const TrainOptions& o, const data::Dataset& ds, const FramesOfPairs& frames, bool c2f,
                         bool resumed, nn::Model& m, RunLog& log) {
  Sequences sq;
  const int64_t t = o.crop;
  for (const auto& p : ds.pairs) {
    if (c2f) break;
    if (p.split != "train" && p.split != "val") continue;
    if (static_cast<int64_t>(p.key_poses.size()) < t + 1) {
      log.line("skipping pair " + p.name + ": " + std::to_string(p.key_poses.size()) + " beats < crop + 1");
      continue;
    }
    (p.split == "train" ? sq.train : sq.val).push_back(make_sequence(p, m.config));
    if (o.mirror && p.split == "train") sq.train.push_back(make_sequence(p, m.config, true));
  }
  for (const auto& [p, fr] : frames) {
    if (static_cast<int64_t>(fr.poses.size()) < t + 1) {
      log.line("skipping pair " + p->name + ": " + std::to_string(fr.poses.size()) + " frames < crop + 1");
      continue;
    }
    (p->split == "train" ? sq.train : sq.val).push_back(make_frame_sequence(p->name, fr, m.config));
    if (o.mirror && p->split == "train") {
      PairFrames mf = fr;
      for (auto& pose : mf.poses) pose = motion::mirrored(pose);
      sq.train.push_back(make_frame_sequence(p->name + " (mirrored)", mf, m.config));
    }
  }
  // Target statistics: fresh runs compute them on the train sequences (mirrored ones included);
  // a resumed run has them in its model's config.
  if (!resumed && o.normalize_targets && !sq.train.empty()) {
    std::vector<Tensor> ys1, ys2;
    for (const auto& s : sq.train) {
      ys1.push_back(s.y1);
      if (s.y2.defined()) ys2.push_back(s.y2);
    }
    m.config.targets1 = target_stats(ys1, false);
    if (!ys2.empty()) m.config.targets2 = target_stats(ys2, true);
    m.config.validate("model config");
  }
  // The coarser key grids after the target statistics, which stay those of every beat (a
  // separate stage 2 run computes the same ones: scripts/merge_stages.py checks it).
  // Stage 2's labels on a grid are curves fitted to the dance at the grid's keys (the fit's
  // default options, which prepare uses; on this machine's threads), so only when stage 2 trains.
  const bool grid_stage2 = o.stage != Stages::kFirst;
  for (const auto& p : ds.pairs) {
    if (c2f || p.split != "train") continue;
    bool fitted_any = false;
    for (int k = 2; k <= o.key_grids; ++k)
      for (int phase = 0; phase < k; ++phase) {
        const std::vector<std::size_t> beats = data::key_grid_beats(p.beat_times_s.size(), k, phase);
        if (static_cast<int64_t>(beats.size()) < t + 1) continue;
        const data::KeyGridPair g = data::key_grid_pair(p, beats, grid_stage2);
        fitted_any = fitted_any || grid_stage2;
        for (const bool mirror : {false, true}) {
          if (mirror && !o.mirror) continue;
          sq.train.push_back(make_key_grid_sequence(p, g, m.config, mirror, k, phase));
        }
      }
    if (fitted_any) log.line("key grids of " + p.name + ": curves fitted");
  }
  normalise_targets(sq.train, m.config.targets1, m.config.targets2);
  normalise_targets(sq.val, m.config.targets1, m.config.targets2);
  if (sq.train.empty()) throw input_error(o.data.string(), ": no train pair has crop + 1 = ", t + 1, " beats");
  return sq;
}

// The networks' parameters and buffers, and the two optimisers.
struct Optimisation {
  std::vector<Tensor> g_params, d_params, buffers;
  torch::optim::Adam opt_g, opt_d;
  Optimisation(const nn::Model& m, double lr)
      : g_params(params_of({m.stage1.get(), m.stage2 ? m.stage2.get() : nullptr})),
        d_params(params_of({m.disc1.get(), m.disc2 ? m.disc2.get() : nullptr})),
        opt_g(g_params, torch::optim::AdamOptions(lr).betas({0.5, 0.999})),
        opt_d(d_params, torch::optim::AdamOptions(lr).betas({0.5, 0.999})) {
    for (const auto* mod : {m.stage1.get(), m.stage2 ? m.stage2.get() : nullptr})
      if (mod)
        for (const auto& b : mod->buffers()) buffers.push_back(b);
  }
};

// One training step on a local batch: the discriminators' step, then the generators' (L2 +
// lambda_adv x adversarial + lambda_motion x motion + lambda_offsets x offsets), gradients and
// BatchNorm statistics averaged over the ranks. -> the losses {l2_1, adv_1, d_1, l2_2, adv_2, d_2,
// motion_1, offsets_2}, averaged
// over the ranks.
Tensor train_step(nn::Model& m, Optimisation& opt, Communicator& comm, const Batch& b, const TrainOptions& o,
                  const RunPlan& plan, int64_t step) {
  Tensor zero = at::zeros({}, at::kFloat);
  Tensor l2_1 = zero, l2_2 = zero, motion_1 = zero, offsets_2 = zero, p1, p2;
  if (plan.on1) {
    // Scheduled sampling (TrainOptions::sampled_passes): the decoder input mixes the ground
    // truth with the network's own predictions, as it will see them when generating.
    const bool feedback = m.config.stage1.feedback;
    Tensor history = feedback ? b.y1 : at::zeros_like(b.y1);  // config.h NetConfig::feedback
    const double p_sampled = feedback ? sampled_probability(o, step, plan.steps) : 0.0;
    if (p_sampled > 0) {
      at::NoGradGuard ng;
      for (int k = 0; k < o.sampled_passes; ++k) {
        const Tensor pred = m.stage1->forward(b.f1, m.stage1->decoder_input(nn::shift_right(history)), b.z1);
        const Tensor use = at::rand({b.y1.size(0), b.y1.size(1), 1}) < p_sampled;
        history = at::where(use, pred, b.y1);
      }
    }
    p1 = m.stage1->forward(b.f1, m.stage1->decoder_input(nn::shift_right(history)), b.z1);
    l2_1 = at::mse_loss(p1, b.y1);
    // The change the network makes from the pose it was given (feedback), else from its own
    // previous output.
    if (o.lambda_motion > 0) motion_1 = motion_loss(p1, feedback ? history : p1, b.y1);
  }
  if (plan.on2) {
    p2 = m.stage2->forward(b.f2, m.stage2->decoder_input(nn::shift_right(b.y2), b.kp), b.z2);
    l2_2 = at::mse_loss(p2, b.y2);
    if (o.lambda_offsets > 0)
      offsets_2 = offsets_loss(p2, b.y2, o.offsets_coarse_only ? b.coarse : at::ones_like(b.coarse));
  }
  // Discriminator step. ref: Goodfellow et al. 2014, the standard (non-saturating) GAN losses.
  opt.opt_d.zero_grad();
  Tensor d1 = zero, d2 = zero;
  if (plan.on1)
    d1 = at::softplus(-m.disc1->forward(b.f1, b.y1)).mean() + at::softplus(m.disc1->forward(b.f1, p1.detach())).mean();
  if (plan.on2)
    d2 = at::softplus(-m.disc2->forward(b.f2, b.y2)).mean() + at::softplus(m.disc2->forward(b.f2, p2.detach())).mean();
  if (plan.on1 || plan.on2) (d1 + d2).backward();
  comm.allreduce_mean(grads_of(opt.d_params));
  opt.opt_d.step();
  // Generator step: L2 + lambda_adv x softplus(-D(G(x))).
  opt.opt_g.zero_grad();
  Tensor a1 = zero, a2 = zero;
  if (plan.on1) a1 = at::softplus(-m.disc1->forward(b.f1, p1)).mean();
  if (plan.on2) a2 = at::softplus(-m.disc2->forward(b.f2, p2)).mean();
  (l2_1 + l2_2 + o.lambda_adv * (a1 + a2) + o.lambda_motion * motion_1 + o.lambda_offsets * offsets_2).backward();
  comm.allreduce_mean(grads_of(opt.g_params));
  opt.opt_g.step();
  at::NoGradGuard ng;
  comm.allreduce_mean(opt.buffers);  // BatchNorm running statistics: the mean over the ranks
  Tensor l = at::stack({l2_1, a1, d1, l2_2, a2, d2, motion_1, offsets_2}).detach().to(at::kFloat);
  comm.allreduce_mean({l});
  return l;
}

// The progress line over the steps since the last one; `acc` holds the summed losses.
std::string progress_line(int64_t step, int64_t steps, int64_t until, const Tensor& mean_losses, double lr,
                          double steps_per_s, int batch) {
  const auto* q = mean_losses.data_ptr<double>();
  char line[480];
  std::snprintf(line, sizeof line,
                "step %lld/%lld  l2_1 %.5f adv_1 %.3f d_1 %.3f motion_1 %.4f  l2_2 %.5f adv_2 %.3f d_2 %.3f offsets_2 %.4f  lr %.1e  "
                "%.2f steps/s %.1f samples/s  ETA %s",
                static_cast<long long>(step), static_cast<long long>(steps), q[0], q[1], q[2], q[6], q[3], q[4], q[5], q[7],
                lr, steps_per_s, steps_per_s * batch,
                format_duration(steps_per_s > 0 ? (until - step) / steps_per_s : -1).c_str());
  return line;
}

// The generators without the discriminators (what a model file holds).
nn::Model generators_of(const nn::Model& m) {
  nn::Model g = m;
  g.disc1 = nn::Discriminator(nullptr);
  g.disc2 = nn::Discriminator(nullptr);
  return g;
}

}  // namespace

namespace {

// The optimisers', RNG's and sampler's state and the validation history of a checkpoint.
void restore_run_state(const LoadedCheckpoint& ck, Optimisation& opt, const std::string& source, RunLog& log,
                       int64_t& step, std::uint64_t& sampler_state, nlohmann::json& val_history) {
  apply_optimizer_state(opt.opt_g, ck.opt_g, source);
  apply_optimizer_state(opt.opt_d, ck.opt_d, source);
  apply_rng_state(ck.rng, source);
  step = ck.state.step;
  sampler_state = ck.state.sampler_state;
  val_history = nlohmann::json::parse(ck.state.val_history_json);
  log.line("resumed from " + source + " at step " + std::to_string(step));
}

// The log's first line: the data, the networks' sizes, the processes and the run's length.
std::string run_header(const TrainOptions& o, const nn::Model& m, const Sequences& seqs, const CropSampler& sampler,
                       bool c2f, int world, int64_t steps) {
  const std::string t = std::to_string(o.crop);
  return "train: " + std::to_string(seqs.train.size()) + " train / " + std::to_string(seqs.val.size()) +
         " val pairs, " + std::to_string(sampler.windows()) + " crops of " + t + (c2f ? " frames" : " beats") +
         "; stage 1 " + std::to_string(m.stage1->parameter_count()) + " + stage 2 " +
         std::to_string(m.stage2 ? m.stage2->parameter_count() : 0) + " parameters" +
         (c2f ? " (curve_to_frames: one network, crops of " + t + " frames at 60 fps)" : "") + "; " +
         std::to_string(world) + " process(es) x " + std::to_string(at::get_num_threads()) + " thread(s); " +
         std::to_string(steps) + " steps, batch " + std::to_string(o.batch) + ", lambda_adv " + fmt("%g", o.lambda_adv);
}

// The progress lines: the losses averaged over the steps since the last line, and the speed.
class StepLog {
 public:
  explicit StepLog(int64_t step) : last_(std::chrono::steady_clock::now()), last_step_(step) {}
  void add(const Tensor& losses) {
    acc_ += losses.to(at::kDouble);
    ++n_;
  }
  std::string line(int64_t step, int64_t steps, int64_t until, double lr, int batch) {
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last_).count();
    const double sps = dt > 0 ? static_cast<double>(step - last_step_) / dt : 0;
    std::string text = progress_line(step, steps, until, acc_ / std::max(1, n_), lr, sps, batch);
    acc_.zero_();
    n_ = 0;
    last_ = now;
    last_step_ = step;
    return text;
  }

 private:
  Tensor acc_ = at::zeros({8}, at::kDouble);
  int n_ = 0;
  std::chrono::steady_clock::time_point last_;
  int64_t last_step_;
};

// Every rank starts from rank 0's weights, optimiser-visible buffers and discriminators.
void broadcast_state(Optimisation& opt, Communicator& comm) {
  at::NoGradGuard ng;
  std::vector<Tensor> all = opt.g_params;
  all.insert(all.end(), opt.d_params.begin(), opt.d_params.end());
  all.insert(all.end(), opt.buffers.begin(), opt.buffers.end());
  comm.broadcast(all, 0);
}

std::string baselines_text(const Baselines& b, bool c2f) {
  return "baselines on val (" + std::to_string(b.mean_pose.steps1) + (c2f ? " frames): mean pose " : " beats): mean pose ") +
         val_text({b.mean_pose.l2_stage1, b.mean_pose.l2_stage2}) + "; nearest train crop in music features " +
         val_text({b.nearest.l2_stage1, b.nearest.l2_stage2});
}

// Steps and samples per second over the steps this process ran (`wall_s` seconds).
void set_throughput(TrainResult& res, double wall_s, int batch) {
  if (!(wall_s > 0) || res.end_step <= res.start_step) return;
  res.steps_per_s = static_cast<double>(res.end_step - res.start_step) / wall_s;
  res.samples_per_s = res.steps_per_s * batch;
}

// After the last step: the test aid's per-rank weights (--dump-params) and, when the run is
// complete (`final_model`, rank 0), the model file.
void write_outputs(const TrainOptions& o, nn::Model& m, int rank, bool final_model, RunLog& log, TrainResult& res) {
  if (!o.dump_params.empty()) {
    const auto bytes = nn::model_to_bytes(generators_of(m));
    write_file_atomic(o.dump_params.string() + ".rank" + std::to_string(rank), std::string(bytes.begin(), bytes.end()));
  }
  if (!final_model) return;
  res.model_file = o.out_dir / "model.dfm";
  save_model_file(res.model_file, generators_of(m));
  log.line("wrote " + res.model_file.string() + " (" + fmt("%.2f", res.steps_per_s) + " steps/s, " +
           fmt("%.1f", res.samples_per_s) + " samples/s over steps " + std::to_string(res.start_step) + ".." +
           std::to_string(res.end_step) + ")");
}

}  // namespace

void TrainOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw usage_error("train options: ", what);
  };
  need(steps >= 0, "--steps must be >= 0");
  need(until >= -1, "--until must be >= -1");
  need(batch >= 1, "--batch must be >= 1");
  need(crop >= 2, "--crop must be at least 2 beats");
  need(std::isfinite(lr) && lr >= 0, "--lr must be >= 0");
  need(std::isfinite(lambda_adv) && lambda_adv >= 0, "--lambda-adv must be >= 0");
  need(std::isfinite(lambda_motion) && lambda_motion >= 0, "--lambda-motion must be >= 0");
  need(std::isfinite(lambda_offsets) && lambda_offsets >= 0, "--lambda-offsets must be >= 0");
  need(lambda_offsets == 0 || normalize_targets, "--lambda-offsets needs normalised targets (drop --raw-targets)");
  need(!offsets_coarse_only || key_grids > 1, "--offsets-coarse-only needs --key-grids above 1");
  need(!offsets_coarse_only || lambda_offsets > 0, "--offsets-coarse-only needs --lambda-offsets above 0");
  need(lambda_offsets == 0 || (stage != Stages::kFirst && variant != "curve_to_frames"),
       "--lambda-offsets is a loss of stage 2: not with --stage 1 or curve_to_frames");
  need(key_grids >= 1 && key_grids <= 4, "--key-grids must be in [1, 4]");
  need(key_grids == 1 || variant != "curve_to_frames", "--key-grids above 1 is for the key-pose stage, not curve_to_frames");
  need(checkpoint_every >= 0, "--checkpoint-every must be >= 0");
  need(val_every >= 0, "--val-every must be >= 0");
  need(log_every >= 1, "--log-every must be >= 1");
  need(threads >= 0, "--threads must be >= 0");
  need(throttle_ms >= 0, "throttle_ms must be >= 0");
  need(sampled_passes >= 0, "scheduled sampling passes must be >= 0");
  need(sampled_max >= 0 && sampled_max <= 1, "scheduled sampling p must be in [0, 1]");
  need(std::isfinite(dropout) && dropout < 1, "--dropout must be < 1");
}

TrainResult train(const TrainOptions& in) {
  in.validate();
  TrainOptions o = in;
  TrainResult res;
  auto comm = Communicator::from_environment();
  const int rank = comm->rank(), world = comm->world_size();
  const bool lead = rank == 0;
  set_threads(o, world);
  // The dataset first: a missing or corrupt one is refused before the output folder and its
  // log are made (no output left behind, docs/HARDENING.md).
  data::Dataset ds = data::load_dataset(o.data);
  std::error_code ec;
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) throw output_error(o.out_dir.string(), ": cannot create the output folder (", ec.message(), ")");
  RunLog log(o.out_dir / "train.log", lead, o.progress);

  std::optional<LoadedCheckpoint> ck = resume_checkpoint(o, log, res);
  const RunPlan plan = plan_run(o, ck, world, log);
  const int64_t steps = plan.steps;
  const bool c2f = plan.c2f;
  for (const auto& p : ds.pairs) check_pair(p, o.data.string());

  // The model: fresh (config + statistics of the train split) or the checkpoint's.
  FramesOfPairs frames = c2f ? frames_of_pairs(ds, log) : FramesOfPairs{};
  scope_features(ds, frames, run_feature_scope(o, plan, ck));
  const bool resumed = ck.has_value();
  nn::Model m = ck ? ck->model : fresh_model(o, plan, ds, frames);
  if (!m.has_discriminators()) throw model_error("checkpoint: no discriminators");
  freeze_batchnorm(*m.stage1, o.freeze_batchnorm);
  if (m.stage2) freeze_batchnorm(*m.stage2, o.freeze_batchnorm);
  m.disc1->train();
  if (m.disc2) m.disc2->train();

  const int64_t t = o.crop;
  const Sequences seqs = make_sequences(o, ds, frames, c2f, resumed, m, log);
  const std::vector<Sequence>& train_seqs = seqs.train;
  const std::vector<Sequence>& val_seqs = seqs.val;
  frames.clear();
  const TargetScale scale = TargetScale::of(m.config);
  const CropSampler sampler(train_seqs, t);
  Optimisation opt(m, o.lr);

  int64_t step = 0;
  std::uint64_t sampler_state = mix(o.seed, 0x5A17u);
  nlohmann::json val_history = nlohmann::json::array();
  if (ck) restore_run_state(*ck, opt, res.resumed_from, log, step, sampler_state, val_history);
  ck.reset();
  broadcast_state(opt, *comm);
  const int64_t until = o.until > 0 ? std::min(o.until, steps) : steps;
  res.start_step = step;
  if (step == 0 || !o.resume) log.line(run_header(o, m, seqs, sampler, c2f, world, steps));

  res.baselines = lead ? baselines(train_seqs, val_seqs, t, c2f ? 60 : 2, scale) : Baselines{};
  if (lead && !val_seqs.empty()) log.line(baselines_text(res.baselines, c2f));

  auto save = [&](int64_t at_step) {
    if (!lead) return;
    CheckpointState s{at_step, options_json(o, steps).dump(), sampler_state, val_history.dump()};
    save_checkpoint(checkpoint_path(o.out_dir, at_step), s, m, opt.opt_g, opt.opt_d);
    const auto all = list_checkpoints(o.out_dir);
    for (std::size_t i = 2; i < all.size(); ++i) std::filesystem::remove(all[i], ec);  // keep the last two
  };
  auto run_val = [&](int64_t at_step) {
    if (!lead || val_seqs.empty()) return;
    const ValLosses v = validate(m, val_seqs, t, plan.on1, plan.on2, o.free_running_val);
    freeze_batchnorm(*m.stage1, o.freeze_batchnorm);  // validate() set the networks back to train()
    if (m.stage2) freeze_batchnorm(*m.stage2, o.freeze_batchnorm);
    res.val.emplace_back(at_step, v);
    val_history.push_back(val_json(at_step, v));
    log.line("val step " + std::to_string(at_step) + ": " + val_text(v));
  };

  const int local_b = o.batch / world;
  const auto t0 = std::chrono::steady_clock::now();
  StepLog steps_log(step);
  while (step < until) {
    const double lr = learning_rate(o.lr, step, steps);
    set_lr(opt.opt_g, lr);
    set_lr(opt.opt_d, lr);
    torch::manual_seed(mix(mix(o.seed, static_cast<std::uint64_t>(step)), static_cast<std::uint64_t>(rank)));  // dropout
    const auto crops_all = sampler.draw(o.batch, sampler_state);
    const std::vector<Crop> crops(crops_all.begin() + rank * local_b, crops_all.begin() + (rank + 1) * local_b);
    const Batch b = make_batch(train_seqs, crops, t, m.config);
    steps_log.add(train_step(m, opt, *comm, b, o, plan, step));
    ++step;
    if (o.throttle_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(o.throttle_ms));

    if ((o.log_every > 0 && step % o.log_every == 0) || step == until)
      log.line(steps_log.line(step, steps, until, lr, o.batch));
    const bool val_now = o.val_every > 0 && step % o.val_every == 0;
    if (val_now && step != steps) run_val(step);
    if (step == steps) run_val(step);
    if ((o.checkpoint_every > 0 && step % o.checkpoint_every == 0) || step == until) save(step);
  }
  res.end_step = step;
  set_throughput(res, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), o.batch);
  write_outputs(o, m, rank, lead && step == steps, log, res);
  comm->barrier();
  return res;
}

}  // namespace df::train

#include "eval/motion_metrics.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <optional>

#include "base/error.h"
#include "base/fft.h"
#include "base/log.h"
#include "eval/frechet.h"

namespace df::eval {

using motion::kNumJoints;
using motion::PerJoint;
using motion::Quat;
using motion::Vec3;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using cd = std::complex<double>;

// ---------------------------------------------------------------------------------------------

// Positions relative to the clip's frame-0 root ("zero start", Bailando metrics_new.py).
std::vector<PerJoint<Vec3>> zero_start(const ClipJoints& j) {
  std::vector<PerJoint<Vec3>> out = j.positions_m;
  if (out.empty()) return out;
  const Vec3 r0 = out[0][0];
  for (auto& f : out)
    for (auto& p : f) p = p - r0;
  return out;
}

std::vector<double> flatten(const PerJoint<Vec3>& p) {
  std::vector<double> v;
  v.reserve(3 * kNumJoints);
  for (const auto& q : p) {
    v.push_back(q.x);
    v.push_back(q.y);
    v.push_back(q.z);
  }
  return v;
}

struct Standardizer {
  std::vector<double> mean, std;
};

// ref: Bailando utils/metrics_new.py quantized_metrics: mean / std (ddof 0) of the GT features.
Standardizer make_standardizer(const std::vector<std::vector<double>>& ref) {
  Standardizer s;
  const size_t d = ref.front().size();
  s.mean.assign(d, 0.0);
  s.std.assign(d, 0.0);
  for (const auto& r : ref)
    for (size_t k = 0; k < d; ++k) s.mean[k] += r[k];
  for (auto& m : s.mean) m /= static_cast<double>(ref.size());
  for (const auto& r : ref)
    for (size_t k = 0; k < d; ++k) s.std[k] += (r[k] - s.mean[k]) * (r[k] - s.mean[k]);
  for (auto& v : s.std) v = std::sqrt(v / static_cast<double>(ref.size()));
  return s;
}

std::vector<std::vector<double>> standardize(const Standardizer& s,
                                       const std::vector<std::vector<double>>& x) {
  std::vector<std::vector<double>> out = x;
  for (auto& r : out) {
    if (r.size() != s.mean.size()) throw input_error("feature dimension mismatch");
    for (size_t k = 0; k < r.size(); ++k) r[k] = (r[k] - s.mean[k]) / (s.std[k] + 1e-10);
  }
  return out;
}

// Joint indices for the geometric features (manual.py SMPL_JOINT_NAMES = SMPL order), and the
// virtual points.
enum J : int {
  kRoot = 0, kLHip = 1, kRHip = 2, kBelly = 3, kLKnee = 4, kRKnee = 5, kSpine = 6,
  kLAnkle = 7, kRAnkle = 8, kChest = 9, kLToes = 10, kRToes = 11, kNeck = 12,
  kLInShoulder = 13, kRInShoulder = 14, kHead = 15, kLShoulder = 16, kRShoulder = 17,
  kLElbow = 18, kRElbow = 19, kLWrist = 20, kRWrist = 21, kLHand = 22, kRHand = 23,
  kZero = -1, kYUnit = -2, kMinusYUnit = -3, kYMin = -4,
};

}  // namespace

// ---------------------------------------------------------------------------------------------

double mean_ignoring_nan(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v) {
    if (std::isnan(x)) continue;
    s += x;
    ++n;
  }
  return n ? s / n : kNaN;
}

// Strict local minima (argrelextrema(x, np.less), order 1, mode 'clip': never the end points).
std::vector<int> strict_local_minima(const std::vector<double>& x) {
  std::vector<int> out;
  for (size_t i = 1; i + 1 < x.size(); ++i)
    if (x[i] < x[i - 1] && x[i] < x[i + 1]) out.push_back(static_cast<int>(i));
  return out;
}

void MetricsOptions::validate() const {
  if (!std::isfinite(fps) || fps <= 0) throw usage_error("metrics options: fps must be finite and > 0, got ", fps);
  if (!std::isfinite(bc_sigma_s) || bc_sigma_s <= 0)
    throw usage_error("metrics options: bc_sigma_s (the BC sigma) must be finite and > 0 s, got ", bc_sigma_s);
  if (!std::isfinite(bc_speed_smoothing_s) || bc_speed_smoothing_s < 0)
    throw usage_error("metrics options: bc_speed_smoothing_s must be finite and >= 0 s, got ", bc_speed_smoothing_s);
  if (!std::isfinite(foot_skating_speed_m_per_s) || foot_skating_speed_m_per_s <= 0)
    throw usage_error("metrics options: foot_skating_speed_m_per_s must be finite and > 0 m/s, got ",
                      foot_skating_speed_m_per_s);
  if (!std::isfinite(fd_eps) || fd_eps <= 0)
    throw usage_error("metrics options: fd_eps must be finite and > 0, got ", fd_eps);
}

ClipJoints clip_joints(const motion::MotionClip& clip, double fps, const std::string& source, bool with_rotations) {
  clip.validate(source);
  if (!std::isfinite(fps) || fps <= 0) throw usage_error("metrics: fps must be > 0, got ", fps);
  // No copy of a clip already at fps (a 1-hour dance at 60 fps is 170 MB).
  std::optional<motion::MotionClip> resampled;
  if (std::abs(clip.fps - fps) > 1e-9) resampled.emplace(clip.resampled(fps));
  const motion::MotionClip& c = resampled ? *resampled : clip;
  if (c.num_frames() < kMinFrames) {
    throw input_error(source, ": ", c.num_frames(), " frames at ", fps,
                      " fps; the metrics need at least ", kMinFrames);
  }
  ClipJoints j;
  j.fps = fps;
  j.positions_m = motion::joint_positions(motion::smpl_skeleton(), c);
  if (!with_rotations) return j;
  j.rotations.reserve(c.frames.size());
  for (const auto& f : c.frames) j.rotations.push_back(f.local_rotations);
  // Canonical signs: frame 0 with w >= 0, then dot >= 0 with the previous frame (docs/DESIGN.md §2).
  for (int k = 0; k < kNumJoints; ++k) {
    if (j.rotations[0][k].w < 0) j.rotations[0][k] = motion::negated(j.rotations[0][k]);
    for (size_t t = 1; t < j.rotations.size(); ++t) {
      if (motion::dot(j.rotations[t - 1][k], j.rotations[t][k]) < 0)
        j.rotations[t][k] = motion::negated(j.rotations[t][k]);
    }
  }
  return j;
}

// ---- NPSS ----

// The official compute_npss loop body.
void npss_accumulate(const FeatureSequence& gt, const FeatureSequence& pred, bool complex_power,
                     size_t s, double& weighted, double& total_weight) {
  // ref: cr7anand/neural_temporal_models metrics.py compute_npss (../shared/docs/METRICS.md §8).
  const size_t t_len = gt.size();
  if (pred.size() != t_len || t_len == 0) {
    throw input_error("npss: sequence ", s, " has ", t_len, " ground-truth frames and ",
                      pred.size(), " predicted frames");
  }
  const size_t dims = gt[0].size();
  for (size_t t = 0; t < t_len; ++t) {
    if (gt[t].size() != dims || pred[t].size() != dims)
      throw input_error("npss: sequence ", s, " frame ", t, " has the wrong dimension");
  }
  std::vector<double> xg(t_len), xp(t_len), pg(t_len), pp(t_len);
  const Dft fft(t_len);  // base/fft.h: any length
  for (size_t d = 0; d < dims; ++d) {
    for (size_t t = 0; t < t_len; ++t) {
      xg[t] = gt[t][d];
      xp[t] = pred[t][d];
    }
    std::vector<cd> fg, fp;
    fft.real_pair(xg, xp, fg, fp);
    double tg = 0, tp = 0;
    for (size_t f = 0; f < t_len; ++f) {
      // The official code stores the FFT in a real array: Re(X)^2 (the quirk).
      pg[f] = complex_power ? std::norm(fg[f]) : fg[f].real() * fg[f].real();
      pp[f] = complex_power ? std::norm(fp[f]) : fp[f].real() * fp[f].real();
      tg += pg[f];
      tp += pp[f];
    }
    double cg = 0, cp = 0, emd = 0;
    for (size_t f = 0; f < t_len; ++f) {
      cg += tg != 0 ? pg[f] / tg : 0.0;
      cp += tp != 0 ? pp[f] / tp : 0.0;
      emd += std::abs(cp - cg);  // ref: np.linalg.norm(cdf_pred - cdf_gt, ord=1)
    }
    weighted += emd * tg;  // ref: np.average(emd, weights=seq_feature_power)
    total_weight += tg;
  }
}

double npss(const std::vector<FeatureSequence>& gt, const std::vector<FeatureSequence>& pred,
            bool complex_power) {
  if (gt.size() != pred.size()) {
    throw input_error("npss: ", gt.size(), " ground-truth sequences but ", pred.size(),
                      " predictions");
  }
  double weighted = 0, total_weight = 0;
  for (size_t s = 0; s < gt.size(); ++s) {
    npss_accumulate(gt[s], pred[s], complex_power, s, weighted, total_weight);
  }
  return total_weight > 0 ? weighted / total_weight : kNaN;
}

FeatureSequence npss_features(const ClipJoints& joints) {
  const auto pos = zero_start(joints);
  FeatureSequence out(pos.size());
  for (size_t t = 0; t < pos.size(); ++t) {
    auto& v = out[t];
    v.reserve(7 * kNumJoints);
    for (int k = 0; k < kNumJoints; ++k) {
      const Quat& q = joints.rotations[t][k];
      v.insert(v.end(), {q.x, q.y, q.z, q.w, pos[t][k].x, pos[t][k].y, pos[t][k].z});
    }
  }
  return out;
}

// ---- PFD / VFD / PVar ----

FeatureSequence position_features(const ClipJoints& joints) {
  FeatureSequence out;
  out.reserve(joints.positions_m.size());
  for (const auto& f : joints.positions_m) {
    PerJoint<Vec3> rel;
    for (int k = 0; k < kNumJoints; ++k) rel[k] = f[k] - f[0];
    out.push_back(flatten(rel));
  }
  return out;
}

FeatureSequence velocity_features(const ClipJoints& joints) {
  FeatureSequence out;
  const auto& p = joints.positions_m;
  for (size_t t = 0; t + 1 < p.size(); ++t) {
    PerJoint<Vec3> v;
    for (int k = 0; k < kNumJoints; ++k) v[k] = (p[t + 1][k] - p[t][k]) * joints.fps;
    out.push_back(flatten(v));
  }
  return out;
}

double position_variance(const std::vector<ClipJoints>& clips) {
  if (clips.size() < 2) return kNaN;
  std::vector<std::vector<PerJoint<Vec3>>> pos;
  size_t t_len = std::numeric_limits<size_t>::max();
  for (const auto& c : clips) {
    pos.push_back(zero_start(c));
    t_len = std::min(t_len, pos.back().size());
  }
  const double n = static_cast<double>(clips.size());
  double total = 0;
  for (size_t t = 0; t < t_len; ++t) {
    for (int k = 0; k < kNumJoints; ++k) {
      Vec3 mean;
      for (const auto& p : pos) mean += p[t][k];
      mean = mean / n;
      double var = 0;  // ddof 0, summed over x, y, z
      for (const auto& p : pos) {
        const Vec3 d = p[t][k] - mean;
        var += motion::dot(d, d);
      }
      total += var / n;
    }
  }
  return total / (static_cast<double>(t_len) * kNumJoints);
}

// ---- BC ----

std::vector<double> mean_joint_speed(const ClipJoints& joints) {
  const auto& p = joints.positions_m;
  std::vector<double> s;
  for (size_t t = 1; t + 1 < p.size(); ++t) {
    double sum = 0;
    for (int k = 0; k < kNumJoints; ++k) sum += motion::norm(p[t + 1][k] - p[t - 1][k]);
    s.push_back(sum / kNumJoints * joints.fps / 2.0);  // central difference, m/s
  }
  return s;
}

std::vector<double> gaussian_filter_reflect(const std::vector<double>& x, double sigma) {
  // ref: scipy.ndimage.gaussian_filter1d (scipy 1.10): radius = int(truncate * sigma + 0.5),
  // truncate 4.0, weights exp(-0.5 k^2 / sigma^2) normalised, mode 'reflect' (d c b a | a b c d).
  const int n = static_cast<int>(x.size());
  if (n == 0 || sigma <= 0) return x;
  const int radius = static_cast<int>(4.0 * sigma + 0.5);
  std::vector<double> w(2 * radius + 1);
  double wsum = 0;
  for (int k = -radius; k <= radius; ++k) {
    w[k + radius] = std::exp(-0.5 * k * k / (sigma * sigma));
    wsum += w[k + radius];
  }
  for (auto& v : w) v /= wsum;
  auto at = [&](int i) {
    const int period = 2 * n;
    int m = i % period;
    if (m < 0) m += period;
    return x[m < n ? m : period - 1 - m];
  };
  std::vector<double> out(n);
  for (int i = 0; i < n; ++i) {
    double s = 0;
    for (int k = -radius; k <= radius; ++k) s += w[k + radius] * at(i + k);
    out[i] = s;
  }
  return out;
}

std::vector<double> kinematic_beats_s(const ClipJoints& joints, double smoothing_s) {
  std::vector<double> s = mean_joint_speed(joints);  // s[i] is frame i + 1
  if (smoothing_s > 0) s = gaussian_filter_reflect(s, smoothing_s * joints.fps);
  std::vector<double> beats;
  const int n = static_cast<int>(s.size());
  // Differences below 1e-9 of the peak speed are rounding, not motion: such values count as
  // equal, so that a constant-speed stretch does not produce beats from floating-point noise.
  double peak = 0;
  for (double v : s) peak = std::max(peak, v);
  const double tol = 1e-9 * peak + 1e-12;
  int i = 1;
  while (i < n - 1) {
    if (!(s[i] < s[i - 1] - tol)) {
      ++i;
      continue;
    }
    int e = i;  // extent of a flat run starting at i
    while (e + 1 < n && std::abs(s[e + 1] - s[i]) <= tol) ++e;
    if (e + 1 < n && s[i] < s[e + 1] - tol) beats.push_back((0.5 * (i + e) + 1.0) / joints.fps);
    i = e + 1;
  }
  return beats;
}

double beat_consistency(const std::vector<double>& kin, const std::vector<double>& music,
                        double sigma_s, double duration_s) {
  // ref: DanceFormer (AAAI 2022) Eq. 1, averaged over the music beats (../shared/docs/METRICS.md §0).
  double sum = 0;
  int n = 0;
  for (double ty : music) {
    if (ty < -1e-9 || ty > duration_s + 1e-9) continue;
    ++n;
    double best = std::numeric_limits<double>::infinity();
    for (double tx : kin) best = std::min(best, std::abs(tx - ty));
    if (std::isfinite(best)) sum += std::exp(-best * best / (2 * sigma_s * sigma_s));
  }
  return n ? sum / n : kNaN;
}

// ---- AIST++ features ----

std::vector<double> kinetic_features(const ClipJoints& joints, bool corrected) {
  // ref: google/aistplusplus_api aist_plusplus/features/kinetic.py + utils.py (the version with
  // the energy-expenditure bug, as Bailando vendors it), ../shared/docs/METRICS.md §2.
  const auto p = zero_start(joints);
  const int T = static_cast<int>(p.size());
  if (T < 3) throw input_error("kinetic features need at least 3 frames, got ", T);
  const double dt = 1.0 / joints.fps;
  constexpr int kWindow = 2;
  std::vector<double> out;
  out.reserve(3 * kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    double ke_h = 0, ke_v = 0, ee = 0;
    for (int i = 1; i < T; ++i) {
      Vec3 sum;
      int cnt = 0;
      for (int k = -kWindow; k <= kWindow; ++k) {
        if (i + k - 1 < 0 || i + k >= T) continue;
        sum += p[i + k][j] - p[i + k - 1][j];
        ++cnt;
      }
      const Vec3 v = sum / (cnt * dt);
      ke_h += v.x * v.x + v.z * v.z;  // y up: horizontal = (x, z)
      ke_v += v.y * v.y;
      Vec3 acc;
      int cnt2 = 0;
      for (int k = -kWindow; k <= kWindow; ++k) {
        if (i + k - 1 < 0 || i + k + 1 >= T) continue;
        const Vec3 v2 = (p[i + k + 1][j] - p[i + k][j]) / dt;
        // The reference's bug: only the second term is divided by dt.
        const Vec3 v1 = corrected ? (p[i + k][j] - p[i + k - 1][j]) / dt
                                  : p[i + k][j] - p[i + k - 1][j] / dt;
        acc += (v2 - v1) / dt;
        ++cnt2;
      }
      ee += motion::norm(acc / cnt2);
    }
    out.push_back(ke_h / (T - 1));
    out.push_back(ke_v / (T - 1));
    out.push_back(ee / (T - 1));
  }
  return out;
}

namespace {

// The reference's template skeleton (manual.py ManualFeatures.__init__): the lengths its
// thresholds are multiples of.
struct TemplateLengths {
  double humerus_m, shoulder_width_m, hip_width_m;
};
TemplateLengths template_lengths() {
  const Vec3 l_shoulder{1.99113488e-01, 2.36807942e-01, -1.80702247e-02};
  const Vec3 l_elbow{4.54445392e-01, 2.21158922e-01, -4.10167128e-02};
  const Vec3 r_shoulder{-1.91692337e-01, 2.36928746e-01, -1.23055102e-02};
  const Vec3 l_hip{5.64076714e-02, -3.23069185e-01, 1.09197125e-02};
  const Vec3 r_hip{-6.24834076e-02, -3.31302464e-01, 1.50412619e-02};
  return {motion::norm(l_shoulder - l_elbow), motion::norm(l_shoulder - r_shoulder), motion::norm(l_hip - r_hip)};
}

}  // namespace

std::vector<double> geometric_features(const ClipJoints& joints, bool corrected) {
  // ref: google/aistplusplus_api aist_plusplus/features/manual.py (091f00b) + utils.py,
  // ../shared/docs/METRICS.md §3.
  const auto pos = zero_start(joints);
  const int T = static_cast<int>(pos.size());
  if (T < 2) throw input_error("geometric features need at least 2 frames, got ", T);
  const TemplateLengths lengths = template_lengths();
  const double hl = lengths.humerus_m, sw = lengths.shoulder_width_m, hw = lengths.hip_width_m;
  // The reference hard-codes 1/120 s per frame; corrected uses the real frame time.
  const double tpf = corrected ? 1.0 / joints.fps : 1.0 / 120.0;

  int f = 1;
  auto cur = [&](int j) -> Vec3 {
    switch (j) {
      case kZero: return {0, 0, 0};
      case kYUnit: return {0, 1, 0};
      case kMinusYUnit: return {0, -1, 0};
      case kYMin: {
        double m = pos[f][0].y;
        for (const auto& q : pos[f]) m = std::min(m, q.y);
        return {0, m, 0};
      }
      default: return pos[f][j];
    }
  };
  auto prev = [&](int j) -> Vec3 { return pos[f - 1][j]; };
  // NaN from a zero-length direction compares false, as in numpy.
  auto move = [&](int j1, int j2, int j3, int j4, double th) {
    // Reference: vel of j3 relative to j1 (j4 unused). Corrected (Mueller et al. 2005 F_move):
    // vel of j4 relative to j3, along j1 -> j2.
    const Vec3 vel = corrected ? (cur(j4) - cur(j3)) - (prev(j4) - prev(j3))
                               : (cur(j3) - cur(j1)) - (prev(j3) - prev(j1));
    const Vec3 dir = cur(j2) - cur(j1);
    return motion::dot(vel, dir) / motion::norm(dir) / tpf > th;
  };
  auto nmove = [&](int j1, int j2, int j3, int j4, double th) {
    const Vec3 vel = (cur(j4) - cur(j1)) - (prev(j4) - prev(j1));
    const Vec3 n = motion::cross(cur(j3) - cur(j1), cur(j2) - cur(j1));
    return motion::dot(vel, n) / motion::norm(n) / tpf > th;
  };
  auto plane = [&](int a, int b, int c, int p, double th) {
    const Vec3 n = motion::cross(cur(c) - cur(a), cur(b) - cur(a));
    return motion::dot(n, cur(p) - cur(a)) / motion::norm(n) > th;
  };
  auto nplane = [&](int n1, int n2, int a, int p, double th) {
    const Vec3 n = cur(n2) - cur(n1);
    return motion::dot(n, cur(p) - cur(a)) / motion::norm(n) > th;
  };
  auto angle = [&](int j1, int j2, int j3, int j4, double lo, double hi) {
    const Vec3 a = cur(j2) - cur(j1), b = cur(j4) - cur(j3);
    const double c = motion::dot(a, b) / (motion::norm(a) * motion::norm(b));
    const double deg = std::acos(c) * 180.0 / std::numbers::pi;  // NaN outside [-1, 1]
    return deg > lo && deg < hi;
  };
  auto fast = [&](int j, double th) { return motion::norm(cur(j) - prev(j)) / tpf > th; };

  std::vector<double> sum(32, 0.0);
  for (f = 1; f < T; ++f) {
    const bool v[32] = {
        nmove(kNeck, kRHip, kLHip, kRWrist, 1.8 * hl),
        nmove(kNeck, kLHip, kRHip, kLWrist, 1.8 * hl),
        nplane(kChest, kNeck, kNeck, kRWrist, 0.2 * hl),
        nplane(kChest, kNeck, kNeck, kLWrist, 0.2 * hl),
        move(kBelly, kChest, kChest, kRWrist, 1.8 * hl),
        move(kBelly, kChest, kChest, kLWrist, 1.8 * hl),
        angle(kRElbow, kRShoulder, kRElbow, kRWrist, 0, 110),
        angle(kLElbow, kLShoulder, kLElbow, kLWrist, 0, 110),
        nplane(kLShoulder, kRShoulder, kLWrist, kRWrist, 2.5 * sw),
        move(kLWrist, kRWrist, kRWrist, kLWrist, 1.4 * hl),
        move(kRWrist, kRoot, kLWrist, kRoot, 1.4 * hl),
        move(kLWrist, kRoot, kRWrist, kRoot, 1.4 * hl),
        fast(kRWrist, 2.5 * hl),
        fast(kLWrist, 2.5 * hl),
        plane(kRoot, kLHip, kLToes, kRAnkle, 0.38 * hl),
        plane(kRoot, kRHip, kRToes, kLAnkle, 0.38 * hl),
        nplane(kZero, kYUnit, kYMin, kRAnkle, 1.2 * hl),
        nplane(kZero, kYUnit, kYMin, kLAnkle, 1.2 * hl),
        nplane(kLHip, kRHip, kLAnkle, kRAnkle, 2.1 * hw),
        angle(kRKnee, kRHip, kRKnee, kRAnkle, 0, 110),
        angle(kLKnee, kLHip, kLKnee, kLAnkle, 0, 110),
        fast(kRAnkle, 2.5 * hl),
        fast(kLAnkle, 2.5 * hl),
        angle(kNeck, kRoot, kRShoulder, kRElbow, 25, 180),
        angle(kNeck, kRoot, kLShoulder, kLElbow, 25, 180),
        angle(kNeck, kRoot, kRHip, kRKnee, 50, 180),
        angle(kNeck, kRoot, kLHip, kLKnee, 50, 180),
        plane(kRAnkle, kNeck, kLAnkle, kRoot, 0.5 * hl),
        angle(kNeck, kRoot, kZero, kYUnit, 70, 110),
        nplane(kZero, kMinusYUnit, kYMin, kRWrist, -1.2 * hl),
        nplane(kZero, kMinusYUnit, kYMin, kLWrist, -1.2 * hl),
        fast(kRoot, 2.3 * hl),
    };
    for (int k = 0; k < 32; ++k) sum[k] += v[k] ? 1.0 : 0.0;
  }
  for (auto& s : sum) s /= (T - 1);
  return sum;
}

double standardized_fid(const std::vector<std::vector<double>>& generated,
                        const std::vector<std::vector<double>>& reference, double eps) {
  if (generated.size() < 2 || reference.size() < 2) return kNaN;
  const Standardizer s = make_standardizer(reference);
  int flat = 0;
  for (double v : s.std) flat += v == 0.0 ? 1 : 0;
  if (flat > 0) {
    log_warn("FID: ", flat, " of ", s.std.size(),
             " reference features do not vary across the reference clips; the standardisation "
             "(x - mean) / (std + 1e-10) of the reference code scales any difference there by "
             "1e10. Use more reference clips.");
  }
  FrechetOptions fo;
  fo.eps = eps;
  return frechet_distance(standardize(s, generated), standardize(s, reference), fo);
}

double standardized_diversity(const std::vector<std::vector<double>>& features,
                              const std::vector<std::vector<double>>& reference) {
  // ref: Bailando utils/metrics_new.py calculate_avg_distance.
  if (features.size() < 2 || reference.empty()) return kNaN;
  const auto x = standardize(make_standardizer(reference), features);
  double sum = 0;
  long long n = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t j = i + 1; j < x.size(); ++j) {
      double d2 = 0;
      for (size_t k = 0; k < x[i].size(); ++k) d2 += (x[i][k] - x[j][k]) * (x[i][k] - x[j][k]);
      sum += std::sqrt(d2);
      ++n;
    }
  }
  return sum / static_cast<double>(n);
}

// ---- BAS ----

double beat_align_score(const ClipJoints& joints, const std::vector<double>& music_beats_s,
                        bool kernels_in_seconds) {
  // ref: lisiyao21/Bailando utils/beat_align_score.py (calc_db, get_mb, BA), ../shared/docs/METRICS.md §6.
  const auto& p = joints.positions_m;
  std::vector<double> v;
  for (size_t t = 0; t + 1 < p.size(); ++t) {
    double s = 0;
    for (int k = 0; k < kNumJoints; ++k) s += motion::norm(p[t + 1][k] - p[t][k]);
    v.push_back(s / kNumJoints);
  }
  const double smooth_frames = kernels_in_seconds ? joints.fps / 12.0 : 5.0;
  const double sigma_frames = kernels_in_seconds ? 0.05 * joints.fps : 3.0;
  v = gaussian_filter_reflect(v, smooth_frames);
  const std::vector<int> motion_beats = strict_local_minima(v);
  const long long len = static_cast<long long>(v.size());
  std::vector<long long> music;
  for (double t : music_beats_s) {
    const long long f = std::llround(t * joints.fps);
    if (f >= 0 && f < len) music.push_back(f);
  }
  std::sort(music.begin(), music.end());
  music.erase(std::unique(music.begin(), music.end()), music.end());
  if (music.empty()) return kNaN;
  double ba = 0;
  for (long long b : music) {
    if (motion_beats.empty()) continue;  // the reference would raise; the beat scores 0
    double best = std::numeric_limits<double>::infinity();
    for (int m : motion_beats) best = std::min(best, static_cast<double>((m - b) * (m - b)));
    ba += std::exp(-best / 2.0 / (sigma_frames * sigma_frames));
  }
  return ba / static_cast<double>(music.size());
}

// ---- Foot skating, jerk ----

FootSkating foot_skating(const ClipJoints& joints, bool corrected, double speed_m_per_s) {
  // ref: li-ronghui/LODGE metric/foot_skating.py (set_on_ground_139, calc_foot_skating_ratio).
  constexpr int kLAnkleJ = 7, kRAnkleJ = 8, kLToe = 10, kRToe = 11;
  const auto& p = joints.positions_m;
  const double l0 = p[0][kLToe].y, r0 = p[0][kRToe].y;
  const double ground = std::abs(l0 - r0) < 0.02 ? 0.5 * (l0 + r0) : std::min(l0, r0);
  const double threshold_m = speed_m_per_s / joints.fps;  // per-frame displacement
  auto slides = [&](const Vec3& d) {
    return corrected ? std::hypot(d.x, d.z) > threshold_m
                     : std::abs(0.5 * (d.x + d.z)) > threshold_m;  // |mean(v_x, v_z)|
  };
  auto ratio = [&](int ankle, int toe) {
    long long contact = 0, sliding = 0;
    for (size_t t = 0; t < p.size(); ++t) {
      const bool c = p[t][ankle].y - ground <= 0.08 && p[t][toe].y - ground <= 0.05;
      if (!c) continue;
      ++contact;
      if (t + 1 < p.size()) {  // the reference's velocity of the last frame is 0
        if (slides(p[t + 1][ankle] - p[t][ankle]) || slides(p[t + 1][toe] - p[t][toe]))
          ++sliding;
      }
    }
    return contact ? static_cast<double>(sliding) / static_cast<double>(contact) : kNaN;
  };
  return {ratio(kLAnkleJ, kLToe), ratio(kRAnkleJ, kRToe)};
}

double mean_jerk(const ClipJoints& joints, long long* num_terms) {
  // ref: third forward difference, (p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]) / dt^3.
  const auto& p = joints.positions_m;
  const double f3 = joints.fps * joints.fps * joints.fps;
  double sum = 0;
  long long n = 0;
  for (size_t t = 0; t + 3 < p.size(); ++t) {
    for (int k = 0; k < kNumJoints; ++k) {
      const Vec3 d = p[t + 3][k] - p[t + 2][k] * 3.0 + p[t + 1][k] * 3.0 - p[t][k];
      sum += motion::norm(d) * f3;
      ++n;
    }
  }
  if (num_terms) *num_terms = n;
  return n ? sum / static_cast<double>(n) : kNaN;
}

}  // namespace df::eval

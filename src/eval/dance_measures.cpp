#include "eval/dance_measures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "eval/motion_metrics.h"

namespace df::eval {

using motion::kNumJoints;
using motion::PerJoint;
using motion::Vec3;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kLHip = 1, kRHip = 2, kLKnee = 4, kRKnee = 5, kLAnkle = 7, kRAnkle = 8,
              kLToe = 10, kRToe = 11;
constexpr int kFootPoints[] = {kLAnkle, kRAnkle, kLToe, kRToe};

// numpy.median: the middle value, or the mean of the two middle values. NaN when empty.
double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  const double hi = v[m];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + m));
}

// dance_quality.py joint_speed() averaged over joints: mean_joint_speed() (frames 1 .. T-2)
// with frame 0 and frame T-1 copying their neighbours, T values.
std::vector<double> padded_mean_speed(const ClipJoints& joints) {
  std::vector<double> s = mean_joint_speed(joints);
  if (s.empty()) return s;
  s.insert(s.begin(), s.front());
  s.push_back(s.back());
  return s;
}

// The same clip with other positions (the speed helpers read positions and fps only).
ClipJoints with_positions(const ClipJoints& joints, std::vector<PerJoint<Vec3>> positions) {
  ClipJoints j;
  j.fps = joints.fps;
  j.positions_m = std::move(positions);
  return j;
}

// numpy.random.RandomState(seed).random_sample(): MT19937 (the same init_genrand seeding as
// std::mt19937), a = next >> 5, b = next >> 6, (a * 2^26 + b) / 2^53.
class NumpyRandom {
 public:
  explicit NumpyRandom(std::uint32_t seed) : gen_(seed) {}
  double uniform(double lo, double hi) {
    const double a = static_cast<double>(gen_() >> 5), b = static_cast<double>(gen_() >> 6);
    return lo + (hi - lo) * ((a * 67108864.0 + b) / 9007199254740992.0);
  }

 private:
  std::mt19937 gen_;
};

// dance_quality.py bc(): NaN without minima or beats, else paper Eq. 1 over all the beats.
double bc_or_nan(const std::vector<double>& minima_s, const std::vector<double>& beats_s,
                 double sigma_s) {
  if (minima_s.empty() || beats_s.empty()) return kNaN;
  return beat_consistency(minima_s, beats_s, sigma_s, std::numeric_limits<double>::infinity());
}

}  // namespace

const std::vector<DanceMeasureField>& dance_measure_fields() {
  static const std::vector<DanceMeasureField> fields = {
      {"limb", "limb", "m/s; mean joint speed, pelvis-relative, heading removed",
       &DanceMeasures::limb_m_per_s},
      {"jerk25", "jerk25", "m/s^3; mean |third difference| of joint positions at 25 fps",
       &DanceMeasures::jerk25_m_per_s3},
      {"beat_disp", "beat_disp", "m; mean joint displacement between consecutive beats "
                                 "(pelvis-relative, heading removed)",
       &DanceMeasures::beat_disp_m},
      {"path_ratio", "path_ratio", "ratio >= 1; median joint path length / straight line "
                                   "between consecutive beats (lines >= 1 cm)",
       &DanceMeasures::path_ratio},
      {"period_per_beat", "period/beat", "ratio; dominant autocorrelation period of the smoothed "
                                         "mean joint speed (0.25-3 s) / median beat interval",
       &DanceMeasures::period_per_beat},
      {"minima_per_s", "minima/s", "1/s; local minima of the mean joint speed (Gaussian "
                                   "sigma 1/12 s)",
       &DanceMeasures::minima_per_s},
      {"bc01", "bc01", "ratio in [0,1]; BC sigma 0.1 s, smoothed-speed minima vs beats in "
                       "(0.5 s, end - 0.5 s)",
       &DanceMeasures::bc01},
      {"bc01_chance", "bc01_chance", "ratio in [0,1]; bc01 with the beats shifted by "
                                     "uniform[0, beat interval) phases, mean of 30 (seed 0)",
       &DanceMeasures::bc01_chance},
      {"below", "below", "fraction of frames with a foot point > 2 cm below y = 0",
       &DanceMeasures::below_frac},
      {"air", "air", "fraction of frames with both feet > 10 cm above y = 0",
       &DanceMeasures::air_frac},
      {"slide", "slide", "m/s; median horizontal speed of a foot's lowest point in contact "
                         "(< 5 cm)",
       &DanceMeasures::slide_m_per_s},
      {"hip_max", "hip_max", "m/s; largest pelvis speed", &DanceMeasures::hip_max_m_per_s},
      {"knee_hyper", "knee_hyper", "fraction of frames with a knee twist about local x below "
                                   "-10 degrees",
       &DanceMeasures::knee_hyper_frac},
  };
  return fields;
}

std::vector<PerJoint<Vec3>> heading_free_positions(const ClipJoints& joints) {
  // ref: dance_quality.py heading(): left = L_Hip - R_Hip, forward = left x up = (-l_z, 0, l_x),
  // theta = atan2(f_x, f_z); normalized_pose(): r = p - pelvis, rotated by -theta about y.
  std::vector<PerJoint<Vec3>> out;
  out.reserve(joints.positions_m.size());
  for (const auto& f : joints.positions_m) {
    const Vec3 left = f[kLHip] - f[kRHip];
    const double th = std::atan2(-left.z, left.x);
    const double c = std::cos(-th), s = std::sin(-th);
    PerJoint<Vec3> q;
    for (int k = 0; k < kNumJoints; ++k) {
      const Vec3 r = f[k] - f[0];
      q[k] = {c * r.x + s * r.z, r.y, -s * r.x + c * r.z};
    }
    out.push_back(q);
  }
  return out;
}

double limb_speed_m_per_s(const ClipJoints& joints) {
  // ref: dance_check.py measure(): joint_speed(normalized_pose(P), 60).mean().
  const std::vector<double> s = padded_mean_speed(with_positions(joints, heading_free_positions(joints)));
  return mean_ignoring_nan(s);
}

std::vector<double> smoothed_mean_joint_speed(const ClipJoints& joints) {
  // ref: dance_quality.py kin_beats(): gaussian_filter1d(joint_speed(P).mean(1), fps / 12).
  return gaussian_filter_reflect(padded_mean_speed(joints), joints.fps / 12.0);
}

std::vector<double> smoothed_speed_minima_s(const ClipJoints& joints) {
  // ref: dance_quality.py kin_beats(): argrelextrema(vs, np.less) / fps.
  std::vector<double> out;
  for (int i : strict_local_minima(smoothed_mean_joint_speed(joints))) out.push_back(i / joints.fps);
  return out;
}

double dominant_speed_period_s(const ClipJoints& joints, double lo_s, double hi_s) {
  // ref: dance_quality.py autocorr_period(): x = vs - mean(vs), the linear autocorrelation
  // (there through a zero-padded FFT; here summed directly over the lags needed, the same
  // values), ac / ac[0], the highest argrelextrema(ac, np.greater) with lag in [lo, hi].
  const std::vector<double> vs = smoothed_mean_joint_speed(joints);
  const int n = static_cast<int>(vs.size());
  if (n < 3) return kNaN;
  double mean = 0;
  for (double v : vs) mean += v;
  mean /= n;
  std::vector<double> x(vs);
  for (double& v : x) v -= mean;
  const int max_lag = std::min(n - 1, static_cast<int>(std::floor(hi_s * joints.fps)) + 1);
  std::vector<double> ac(max_lag + 1, 0.0);
  for (int k = 0; k <= max_lag; ++k)
    for (int t = 0; t + k < n; ++t) ac[k] += x[t] * x[t + k];
  if (!(ac[0] > 0)) return kNaN;
  double best = -std::numeric_limits<double>::infinity();
  int best_k = -1;
  for (int k = 1; k < max_lag && k < n - 1; ++k) {
    const double lag = k / joints.fps;
    if (lag < lo_s || lag > hi_s) continue;
    if (ac[k] > ac[k - 1] && ac[k] > ac[k + 1] && ac[k] > best) {
      best = ac[k];
      best_k = k;
    }
  }
  return best_k < 0 ? kNaN : best_k / joints.fps;
}

double median_beat_interval_s(const std::vector<double>& beats_s) {
  // ref: dance_quality.py beat_alignment(): ioi = median(diff(beats)).
  std::vector<double> d;
  for (size_t i = 1; i < beats_s.size(); ++i) d.push_back(beats_s[i] - beats_s[i - 1]);
  return median(std::move(d));
}

std::vector<int> beat_frames(const ClipJoints& joints, const std::vector<double>& beats_s) {
  // ref: dance_check.py measure(): kb = beats[(beats > t[0]) & (beats < t[-1])],
  // idx = clip(round(kb * 60), 0, T - 1).
  const int t_len = joints.num_frames();
  const double end_s = (t_len - 1) / joints.fps;
  std::vector<int> out;
  for (double b : beats_s) {
    if (!(b > 0 && b < end_s)) continue;
    const double r = std::nearbyint(b * joints.fps);  // half to even, as numpy.round
    out.push_back(static_cast<int>(std::clamp(r, 0.0, static_cast<double>(t_len - 1))));
  }
  return out;
}

double beat_displacement_m(const ClipJoints& joints, const std::vector<double>& beats_s) {
  // ref: dance_check.py measure(): norm(diff(rel[idx]), axis=-1).mean().
  const std::vector<int> idx = beat_frames(joints, beats_s);
  if (idx.size() < 2) return kNaN;
  const auto q = heading_free_positions(joints);
  double sum = 0;
  for (size_t b = 1; b < idx.size(); ++b)
    for (int k = 0; k < kNumJoints; ++k) sum += motion::norm(q[idx[b]][k] - q[idx[b - 1]][k]);
  return sum / (static_cast<double>(idx.size() - 1) * kNumJoints);
}

double beat_path_ratio(const ClipJoints& joints, const std::vector<double>& beats_s,
                       double min_straight_m) {
  // ref: docs/METRICS.md (path_ratio); the beat frames and heading-free positions of dance_check.py.
  const std::vector<int> idx = beat_frames(joints, beats_s);
  const auto q = heading_free_positions(joints);
  std::vector<double> ratios;
  for (size_t b = 1; b < idx.size(); ++b) {
    for (int k = 0; k < kNumJoints; ++k) {
      const double straight = motion::norm(q[idx[b]][k] - q[idx[b - 1]][k]);
      if (straight < min_straight_m) continue;
      double path = 0;
      for (int t = idx[b - 1]; t < idx[b]; ++t) path += motion::norm(q[t + 1][k] - q[t][k]);
      ratios.push_back(path / straight);
    }
  }
  return median(std::move(ratios));
}

BeatAlignment beat_alignment(const ClipJoints& joints, const std::vector<double>& beats_s,
                             double sigma_s, int shifts) {
  // ref: dance_quality.py beat_alignment(): dur = (T - 1) / fps, b = beats in (0.5, dur - 0.5),
  // bc01 = bc(kin_beats, b), bc01_rand = mean of bc(kin_beats, b + rng.uniform(0, ioi)) over
  // 30 draws of RandomState(0), minima_per_s = len(kin_beats) / dur.
  BeatAlignment out;
  const double dur = (joints.num_frames() - 1) / joints.fps;
  const std::vector<double> minima = smoothed_speed_minima_s(joints);
  out.minima_per_s = dur > 0 ? static_cast<double>(minima.size()) / dur : kNaN;
  std::vector<double> b;
  for (double t : beats_s)
    if (t > 0.5 && t < dur - 0.5) b.push_back(t);
  out.bc01 = bc_or_nan(minima, b, sigma_s);
  const double ioi = median_beat_interval_s(beats_s);
  NumpyRandom rng(0);
  double sum = 0;
  for (int i = 0; i < shifts; ++i) {
    const double u = rng.uniform(0, ioi);
    std::vector<double> shifted = b;
    for (double& t : shifted) t += u;
    sum += bc_or_nan(minima, shifted, sigma_s);
  }
  out.bc01_chance = shifts > 0 ? sum / shifts : kNaN;
  return out;
}

FootMeasures foot_measures(const ClipJoints& joints) {
  // ref: dance_quality.py foot_stats(P, fps) with floor None (y = 0): below2cm_frac,
  // float_frac, contact_hspeed_med.
  const auto& p = joints.positions_m;
  const int t_len = joints.num_frames();
  FootMeasures out;
  if (t_len < 3) return {kNaN, kNaN, kNaN};
  int below = 0, air = 0;
  for (const auto& f : p) {
    double low = std::numeric_limits<double>::infinity();
    for (int j : kFootPoints) low = std::min(low, f[j].y);
    below += low < -0.02;
    air += low > 0.10;
  }
  // Horizontal speed by central differences, the end frames copying their neighbours.
  auto hspeed = [&](int t, int j) {
    const int c = std::clamp(t, 1, t_len - 2);
    const Vec3 d = p[c + 1][j] - p[c - 1][j];
    return std::hypot(d.x, d.z) * joints.fps / 2;
  };
  std::vector<double> contact;
  for (const auto& [ankle, toe] : {std::pair{kLAnkle, kLToe}, std::pair{kRAnkle, kRToe}}) {
    for (int t = 0; t < t_len; ++t) {
      const int low = p[t][ankle].y < p[t][toe].y ? ankle : toe;
      if (p[t][low].y < 0.05) contact.push_back(hspeed(t, low));
    }
  }
  out.below_frac = static_cast<double>(below) / t_len;
  out.air_frac = static_cast<double>(air) / t_len;
  out.slide_m_per_s = median(std::move(contact));
  return out;
}

double hip_max_speed_m_per_s(const ClipJoints& joints) {
  // ref: dance_check.py measure(): norm(diff(P[:, 0]), axis=-1).max() * 60 (forward differences).
  const auto& p = joints.positions_m;
  if (p.size() < 2) return kNaN;
  double m = 0;
  for (size_t t = 1; t < p.size(); ++t) m = std::max(m, motion::norm(p[t][0] - p[t - 1][0]));
  return m * joints.fps;
}

double knee_hyperextension_frac(const ClipJoints& joints, double threshold_deg) {
  // ref: dance_quality.py quat_twist_angle(q, 0): tw = 2 atan2(q_x, q_w), wrapped by
  // (tw + pi) % 2pi - pi; joint_angles(): frames where min over knees 4, 5 of tw (deg) < -10.
  const auto& r = joints.rotations;
  if (r.empty()) return kNaN;
  constexpr double kPi = std::numbers::pi;
  int bent = 0;
  for (const auto& f : r) {
    double lowest = std::numeric_limits<double>::infinity();
    for (int j : {kLKnee, kRKnee}) {
      double tw = 2 * std::atan2(f[j].x, f[j].w);
      tw -= 2 * kPi * std::floor((tw + kPi) / (2 * kPi));
      lowest = std::min(lowest, tw * 180 / kPi);
    }
    bent += lowest < -threshold_deg;
  }
  return static_cast<double>(bent) / static_cast<double>(r.size());
}

DanceMeasures dance_measures(const ClipJoints& at60, const ClipJoints* at25,
                             const std::vector<double>& music_beats_s) {
  DanceMeasures m;
  m.limb_m_per_s = limb_speed_m_per_s(at60);
  // ref: dance_quality.py jerk(P25, 25) is mean_jerk() at 25 fps.
  m.jerk25_m_per_s3 = at25 && at25->num_frames() >= 4 ? mean_jerk(*at25) : kNaN;
  const BeatAlignment ba = beat_alignment(at60, music_beats_s);
  m.minima_per_s = ba.minima_per_s;
  // dance_check.py measures the beats only when len(beats) > 3.
  if (music_beats_s.size() > 3) {
    m.beat_disp_m = beat_displacement_m(at60, music_beats_s);
    m.path_ratio = beat_path_ratio(at60, music_beats_s);
    m.period_per_beat = dominant_speed_period_s(at60) / median_beat_interval_s(music_beats_s);
    m.bc01 = ba.bc01;
    m.bc01_chance = ba.bc01_chance;
  } else {
    m.beat_disp_m = m.path_ratio = m.period_per_beat = m.bc01 = m.bc01_chance = kNaN;
  }
  const FootMeasures f = foot_measures(at60);
  m.below_frac = f.below_frac;
  m.air_frac = f.air_frac;
  m.slide_m_per_s = f.slide_m_per_s;
  m.hip_max_m_per_s = hip_max_speed_m_per_s(at60);
  m.knee_hyper_frac = knee_hyperextension_frac(at60);
  return m;
}

DanceMeasures mean_dance_measures(const std::vector<DanceMeasures>& clips) {
  DanceMeasures out;
  for (const auto& f : dance_measure_fields()) {
    std::vector<double> v;
    v.reserve(clips.size());
    for (const auto& c : clips) v.push_back(c.*(f.member));
    out.*(f.member) = mean_ignoring_nan(v);
  }
  return out;
}

}  // namespace df::eval

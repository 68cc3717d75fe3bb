#include "pipeline/energy.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "cleanup/ik.h"
#include "eval/dance_measures.h"
#include "eval/motion_metrics.h"
#include "motion/math.h"
#include "motion/skeleton.h"

namespace df::pipeline {

namespace {

// The window's weight for an offset of `d` keys (|d| < h + 1): a Hann window that is 0 at
// h + 1 keys, so that every key within h keys counts.
double hann(double d, int h) { return 0.5 + 0.5 * std::cos(M_PI * d / (h + 1)); }

// The knees' hinge ends at straight (cleanup.h: flexion from -5 degrees): a gain above 1 on a
// knee's deviation from its local mean pushes a straightened knee past it, into the cleanup's
// limiter, which then snaps it (measured on the bundled example at gain 2: knees limited in 182
// frames against 29, one 32-degree jump in a frame). So the knees are only ever calmed (a gain
// up to 1 moves them towards their local mean, inside their range); otherwise they follow the
// hips and feet.
bool scaled_joint(int j, double gain) {
  if (j == 0) return false;
  const bool knee = j == cleanup::kLeftLeg.knee || j == cleanup::kRightLeg.knee;
  return !knee || gain <= 1;
}

// A scaled deviation larger than this would come close to the half turn, where the rotation's
// log map wraps to the opposite way round: it is not scaled past it (a deviation already larger
// stays as it is).
constexpr double kMaxScaledDeviationRad = 0.75 * M_PI;

}  // namespace

std::vector<double> interval_speeds_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s) {
  if (keys.size() != times_s.size())
    throw internal_error("interval_speeds_m_per_s: ", keys.size(), " keys but ", times_s.size(), " times");
  std::vector<double> out;
  if (keys.size() < 2) return out;
  eval::ClipJoints joints;
  joints.fps = 1;  // unused: only the positions of each key are read
  joints.positions_m.reserve(keys.size());
  const motion::Skeleton& skel = motion::smpl_skeleton();
  for (const motion::Pose& p : keys) joints.positions_m.push_back(motion::forward_kinematics(skel, p).positions_m);
  const std::vector<motion::PerJoint<motion::Vec3>> free = eval::heading_free_positions(joints);
  out.reserve(keys.size() - 1);
  for (size_t k = 0; k + 1 < keys.size(); ++k) {
    const double dt = times_s[k + 1] - times_s[k];
    if (!(dt > 0)) throw internal_error("interval_speeds_m_per_s: key times do not increase at key ", k + 1);
    double disp = 0;
    for (int j = 0; j < motion::kNumJoints; ++j) disp += motion::norm(free[k + 1][j] - free[k][j]);
    out.push_back(disp / motion::kNumJoints / dt);
  }
  return out;
}

double key_speed_m_per_s(const std::vector<double>& interval_speeds) {
  if (interval_speeds.empty()) return 0;
  double sum = 0;
  for (double v : interval_speeds) sum += v;
  return sum / static_cast<double>(interval_speeds.size());
}

double key_speed_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s) {
  return key_speed_m_per_s(interval_speeds_m_per_s(keys, times_s));
}

std::vector<double> local_key_speeds_m_per_s(const std::vector<double>& interval_speeds, int num_keys) {
  if (static_cast<int>(interval_speeds.size()) != std::max(0, num_keys - 1))
    throw internal_error("local_key_speeds_m_per_s: ", interval_speeds.size(), " intervals for ", num_keys, " keys");
  const int h = kEnergyHalfWindowKeys;
  std::vector<double> out(static_cast<size_t>(std::max(0, num_keys)), 0.0);
  for (int k = 0; k < num_keys; ++k) {
    double sum = 0, wsum = 0;
    // Interval i lies between keys i and i + 1: its centre is i + 0.5.
    for (int i = std::max(0, k - h); i <= std::min(num_keys - 2, k + h - 1); ++i) {
      const double w = hann(i + 0.5 - k, h);
      sum += w * interval_speeds[static_cast<size_t>(i)];
      wsum += w;
    }
    out[static_cast<size_t>(k)] = wsum > 0 ? sum / wsum : 0;
  }
  return out;
}

namespace {

// Every key's joint rotations as their local mean m and the log of the deviation, log(m^-1 q):
// what scale_key_motion scales, computed once for all the gains calibrate_energy tries.
struct Deviations {
  std::vector<motion::PerJoint<motion::Quat>> mean;
  std::vector<motion::PerJoint<motion::Vec3>> log;
};

Deviations deviations(const std::vector<motion::Pose>& keys) {
  const int n = static_cast<int>(keys.size());
  const int h = kEnergyHalfWindowKeys;
  Deviations d;
  d.mean.resize(keys.size());
  d.log.resize(keys.size());
  for (int k = 0; k < n; ++k) {
    for (int j = 1; j < motion::kNumJoints; ++j) {
      const motion::Quat& q = keys[static_cast<size_t>(k)].local_rotations[j];
      motion::Quat sum{0, 0, 0, 0};
      for (int i = std::max(0, k - h); i <= std::min(n - 1, k + h); ++i) {
        const double w = hann(i - k, h);
        motion::Quat r = keys[static_cast<size_t>(i)].local_rotations[j];
        if (motion::dot(r, q) < 0) r = motion::negated(r);
        sum = {sum.x + w * r.x, sum.y + w * r.y, sum.z + w * r.z, sum.w + w * r.w};
      }
      const motion::Quat m = motion::normalized(sum);
      d.mean[static_cast<size_t>(k)][j] = m;
      d.log[static_cast<size_t>(k)][j] = motion::to_axis_angle(motion::conjugate(m) * q);
    }
  }
  return d;
}

std::vector<motion::Pose> scaled(const std::vector<motion::Pose>& keys, const Deviations& d,
                                 const std::vector<double>& gains) {
  std::vector<motion::Pose> out = keys;
  for (size_t k = 0; k < keys.size(); ++k) {
    const double gain = gains[k];
    if (gain == 1) continue;
    for (int j = 0; j < motion::kNumJoints; ++j) {
      if (!scaled_joint(j, gain)) continue;
      const motion::Vec3& v = d.log[k][j];
      const double angle = motion::norm(v);
      double g = gain;
      if (gain > 1 && gain * angle > kMaxScaledDeviationRad) g = std::max(1.0, kMaxScaledDeviationRad / angle);
      out[k].local_rotations[j] = motion::normalized(d.mean[k][j] * motion::from_axis_angle(v * g));
    }
  }
  return out;
}

}  // namespace

std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, const std::vector<double>& gains) {
  if (gains.size() != keys.size())
    throw internal_error("scale_key_motion: ", gains.size(), " gains for ", keys.size(), " keys");
  return scaled(keys, deviations(keys), gains);
}

std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, double gain) {
  return scale_key_motion(keys, std::vector<double>(keys.size(), gain));
}

EnergyGains calibrate_energy(std::vector<motion::Pose>& keys, const std::vector<double>& times_s,
                             const model::EnergyCalibration& cal_in, bool hold_first, bool hold_last,
                             double energy_scale) {
  if (keys.size() != times_s.size())
    throw internal_error("calibrate_energy: ", keys.size(), " keys but ", times_s.size(), " times");
  if (!(energy_scale >= kMinEnergyScale && energy_scale <= kMaxEnergyScale))
    throw internal_error("calibrate_energy: energy scale ", energy_scale, " outside [", kMinEnergyScale, ", ",
                         kMaxEnergyScale, "] (not validated?)");
  const size_t skip_first = hold_first ? 1 : 0, skip_last = hold_last ? 1 : 0;
  if ((!cal_in.enabled() && energy_scale == 1) || keys.size() < skip_first + skip_last + 2) return {};
  if (skip_first + skip_last > 0) {
    // The hold keys' gaps may be a few ms (key_times.h cover_song): left out of every speed.
    std::vector<motion::Pose> inner(keys.begin() + skip_first, keys.end() - skip_last);
    const std::vector<double> inner_t(times_s.begin() + skip_first, times_s.end() - skip_last);
    const EnergyGains g = calibrate_energy(inner, inner_t, cal_in, false, false, energy_scale);
    std::copy(inner.begin(), inner.end(), keys.begin() + skip_first);
    return g;
  }
  model::EnergyCalibration cal = cal_in;
  if (energy_scale != 1) {
    if (!cal.enabled()) cal = model::EnergyCalibration{};  // exponents 1: the keys' own speeds
    cal.log_scale += std::log(energy_scale);
    cal.max_gain *= std::max(energy_scale, 1 / energy_scale);
  }
  EnergyGains out;
  const int n = static_cast<int>(keys.size());
  const std::vector<double> speeds = interval_speeds_m_per_s(keys, times_s);
  const std::vector<double> local = local_key_speeds_m_per_s(speeds, n);
  const double v = key_speed_m_per_s(speeds);
  if (!(v > 0)) return out;
  const double song_target = std::exp(cal.log_scale + cal.exponent * std::log(v));
  std::vector<double> target(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double vk = local[static_cast<size_t>(k)];
    target[static_cast<size_t>(k)] = vk > 0 ? song_target * std::pow(vk / v, cal.local_exponent) : song_target;
  }
  // The local targets' mean is the song's target (so the song-level fit holds exactly).
  double mean_target = 0;
  for (double t : target) mean_target += t / n;
  for (double& t : target) t *= song_target / mean_target;
  const double lo = 1 / cal.max_gain, hi = cal.max_gain;
  const Deviations dev = deviations(keys);
  std::vector<double> gains(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double vk = local[static_cast<size_t>(k)];
    // A key whose neighbourhood does not move has nothing to scale: gain 1 (so that it does not
    // show as a bound in the reported range).
    gains[static_cast<size_t>(k)] = vk > 0 ? std::clamp(target[static_cast<size_t>(k)] / vk, lo, hi) : 1.0;
  }
  // Fixed-point iteration on the realised local speeds; 8 rounds bring the song's key speed to
  // within 1 % of its target wherever the gains are not at their bounds (measured on the val songs).
  for (int it = 0; it < 8; ++it) {
    const std::vector<double> realised =
        local_key_speeds_m_per_s(interval_speeds_m_per_s(scaled(keys, dev, gains), times_s), n);
    for (int k = 0; k < n; ++k) {
      const double r = realised[static_cast<size_t>(k)];
      double& g = gains[static_cast<size_t>(k)];
      if (r > 0) g = std::clamp(g * target[static_cast<size_t>(k)] / r, lo, hi);
    }
  }
  keys = scaled(keys, dev, gains);
  out.mean = 0;
  out.min = hi;
  out.max = lo;
  for (double g : gains) {
    out.mean += g / n;
    out.min = std::min(out.min, g);
    out.max = std::max(out.max, g);
  }
  return out;
}

}  // namespace df::pipeline

#include "data/alignment.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"

namespace df::data {

namespace {

// ref: scipy.ndimage.gaussian_filter1d (mode "reflect" = half-sample symmetric, truncate 4).
std::vector<double> gaussian_smooth(const std::vector<double>& x, double sigma) {
  if (sigma <= 0 || x.size() < 2) return x;
  const int radius = static_cast<int>(4.0 * sigma + 0.5);
  std::vector<double> w(2 * radius + 1);
  double sum = 0;
  for (int i = -radius; i <= radius; ++i) {
    w[i + radius] = std::exp(-0.5 * (i / sigma) * (i / sigma));
    sum += w[i + radius];
  }
  for (double& v : w) v /= sum;
  const long n = static_cast<long>(x.size());
  auto at = [&](long i) {
    // half-sample symmetric reflection: ... x1 x0 | x0 x1 ... x_{n-1} | x_{n-1} x_{n-2} ...
    const long period = 2 * n;
    i %= period;
    if (i < 0) i += period;
    return i < n ? x[i] : x[period - 1 - i];
  };
  std::vector<double> y(x.size());
  for (long k = 0; k < n; ++k) {
    double s = 0;
    for (int i = -radius; i <= radius; ++i) s += w[i + radius] * at(k + i);
    y[k] = s;
  }
  return y;
}

}  // namespace

std::vector<double> kinetic_velocity(const std::vector<motion::PerJoint<motion::Vec3>>& positions,
                                     double fps, double smoothing_s) {
  if (!(fps > 0)) throw usage_error("kinetic_velocity: fps must be positive (got ", fps, ")");
  if (positions.size() < 2) return {};
  // ref: Bailando utils/beat_align_score.py: mean over joints of the per-frame displacement,
  // then gaussian_filter (../shared/docs/METRICS.md §6); here in m/s.
  std::vector<double> v(positions.size() - 1);
  for (size_t k = 0; k + 1 < positions.size(); ++k) {
    double s = 0;
    for (int j = 0; j < motion::kNumJoints; ++j) s += motion::norm(positions[k + 1][j] - positions[k][j]);
    v[k] = s / motion::kNumJoints * fps;
  }
  return gaussian_smooth(v, smoothing_s * fps);
}

std::vector<double> velocity_minima(const std::vector<double>& v, double fps) {
  std::vector<double> out;
  // ref: scipy.signal.argrelextrema(v, np.less) (order 1: strict minima, ends excluded).
  for (size_t k = 1; k + 1 < v.size(); ++k) {
    if (v[k] < v[k - 1] && v[k] < v[k + 1]) out.push_back((static_cast<double>(k) + 0.5) / fps);
  }
  return out;
}

std::vector<double> kinematic_beats(const std::vector<motion::PerJoint<motion::Vec3>>& positions,
                                    double fps, double smoothing_s) {
  if (!(fps > 0)) throw usage_error("kinematic_beats: fps must be positive (got ", fps, ")");
  if (positions.size() < 3) return {};
  return velocity_minima(kinetic_velocity(positions, fps, smoothing_s), fps);
}

double beat_rate_energy(const std::vector<double>& v, double fps, const std::vector<double>& beats,
                        double nominal_start_s, double scale) {
  if (v.size() < 2 || beats.size() < 2) return 0;
  double mean = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double power = 0;
  for (double x : v) power += (x - mean) * (x - mean);
  if (power <= 0) return 0;
  const double first_gap = beats[1] - beats[0], last_gap = beats.back() - beats[beats.size() - 2];
  auto beat_index = [&](double u) {
    if (u <= beats.front()) return (u - beats.front()) / first_gap;
    if (u >= beats.back()) return static_cast<double>(beats.size() - 1) + (u - beats.back()) / last_gap;
    const size_t i = static_cast<size_t>(std::upper_bound(beats.begin(), beats.end(), u) - beats.begin()) - 1;
    return static_cast<double>(i) + (u - beats[i]) / (beats[i + 1] - beats[i]);
  };
  constexpr double kRatios[] = {1.0 / 8.0, 1.0 / 6.0, 0.25, 1.0 / 3.0, 0.5, 1.0, 2.0};
  constexpr int kR = 7;
  double re[kR] = {0}, im[kR] = {0};
  for (size_t k = 0; k < v.size(); ++k) {
    const double u = nominal_start_s + scale * (static_cast<double>(k) + 0.5) / fps;
    const double phase = 2 * M_PI * beat_index(u);
    const double x = v[k] - mean;
    for (int r = 0; r < kR; ++r) {
      re[r] += x * std::cos(kRatios[r] * phase);
      im[r] -= x * std::sin(kRatios[r] * phase);
    }
  }
  double e = 0;
  for (int r = 0; r < kR; ++r) e += re[r] * re[r] + im[r] * im[r];
  return e / (static_cast<double>(v.size()) * power);
}

double beat_consistency(const std::vector<double>& music, const std::vector<double>& kin,
                        double sigma_s, double window_start_s, double window_end_s) {
  if (kin.empty()) return 0;
  const bool windowed = window_end_s > window_start_s;
  double sum = 0;
  int count = 0;
  for (double b : music) {
    if (windowed && (b < window_start_s || b > window_end_s)) continue;
    auto it = std::lower_bound(kin.begin(), kin.end(), b);
    double d = 1e300;
    if (it != kin.end()) d = std::min(d, std::abs(*it - b));
    if (it != kin.begin()) d = std::min(d, std::abs(*(it - 1) - b));
    sum += std::exp(-d * d / (2 * sigma_s * sigma_s));
    ++count;
  }
  return count == 0 ? 0 : sum / count;
}

void AlignmentOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw usage_error("alignment options: ", what);
  };
  need(min_scale > 0 && min_scale <= max_scale && std::isfinite(max_scale),
       "min_scale, max_scale must satisfy 0 < min_scale <= max_scale (finite)");
  need(scale_step > 0 && std::isfinite(scale_step), "scale_step must be finite and > 0");
  need(max_offset_s >= 0 && std::isfinite(max_offset_s), "max_offset_s must be finite and >= 0");
  need(offset_step_s > 0 && std::isfinite(offset_step_s), "offset_step_s must be finite and > 0");
  need(sigma_s > 0 && std::isfinite(sigma_s), "sigma_s must be finite and > 0");
}

Alignment estimate_alignment(const std::vector<double>& music, const std::vector<double>& velocity,
                             double fps, double nominal_start_s, const AlignmentOptions& o) {
  o.validate();
  if (!(fps > 0)) throw usage_error("estimate_alignment: fps must be positive (got ", fps, ")");
  const std::vector<double> kin_local = velocity_minima(velocity, fps);
  const double duration_s = static_cast<double>(velocity.size()) / fps;
  auto bc_at = [&](double scale, double offset) {
    std::vector<double> mapped(kin_local.size());
    for (size_t i = 0; i < kin_local.size(); ++i) mapped[i] = nominal_start_s + offset + scale * kin_local[i];
    const double a = nominal_start_s + offset, b = a + scale * duration_s;
    return beat_consistency(music, mapped, o.sigma_s, a, b);
  };
  Alignment best;
  best.bc_before = bc_at(1.0, 0.0);
  best.energy_before = beat_rate_energy(velocity, fps, music, nominal_start_s, 1.0);
  // (1) The scale: the tempo ratio.
  double best_e = -1;
  const int ns = static_cast<int>(std::floor((o.max_scale - o.min_scale) / o.scale_step + 1e-9)) + 1;
  for (int i = 0; i < ns; ++i) {
    const double scale = o.min_scale + i * o.scale_step;
    const double e = beat_rate_energy(velocity, fps, music, nominal_start_s, scale);
    if (e > best_e + 1e-9 || (std::abs(e - best_e) <= 1e-9 && std::abs(scale - 1) < std::abs(best.scale - 1))) {
      best_e = e;
      best.scale = scale;
    }
  }
  best.energy_after = best_e;
  // (2) The offset: BC at that scale.
  double best_bc = -1;
  // Offsets within half a beat of the upstream reading: BC is periodic in the beat, so a wider
  // range would only pick among equivalent phases.
  double max_offset = o.max_offset_s;
  if (music.size() >= 2) {
    std::vector<double> gaps(music.size() - 1);
    for (size_t i = 0; i + 1 < music.size(); ++i) gaps[i] = music[i + 1] - music[i];
    std::nth_element(gaps.begin(), gaps.begin() + static_cast<long>(gaps.size() / 2), gaps.end());
    max_offset = std::min(max_offset, 0.5 * gaps[gaps.size() / 2]);
  }
  const int no = static_cast<int>(std::floor(max_offset / o.offset_step_s + 1e-9));
  for (int k = -no; k <= no; ++k) {
    const double offset = k * o.offset_step_s;
    const double bc = bc_at(best.scale, offset);
    if (bc > best_bc + 1e-9 || (std::abs(bc - best_bc) <= 1e-9 && std::abs(offset) < std::abs(best.offset_s))) {
      best_bc = bc;
      best.offset_s = offset;
    }
  }
  best.bc_after = best_bc;
  return best;
}

}  // namespace df::data

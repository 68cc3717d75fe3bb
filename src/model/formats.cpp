#include "model/formats.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "motion/skeleton.h"

namespace df::model {

namespace {

// The twist of q about the vertical: q = twist_y(heading) swing, heading in (-pi, pi].
double heading_rad(const motion::Quat& q) {
  if (q.y * q.y + q.w * q.w < 1e-24) return 0.0;  // upside down: no defined twist
  return 2 * std::atan2(q.y, q.w);
}

motion::Quat twist_y(double heading_rad) {
  return {0, std::sin(heading_rad / 2), 0, std::cos(heading_rad / 2)};
}

}  // namespace

KeyPoseVector encode_key_pose(const motion::Pose& pose, KeyPoseFrame frame, RotationSigns signs) {
  const motion::WorldPose w = motion::forward_kinematics(motion::smpl_skeleton(), pose);
  const bool heading_frame = frame == KeyPoseFrame::kHeading;
  const motion::Quat& root = pose.local_rotations[0];
  const double heading = heading_frame ? heading_rad(root) : 0.0;
  const motion::Quat unturn = motion::conjugate(twist_y(heading));
  KeyPoseVector v{};
  for (int j = 0; j < kNumJoints; ++j) {
    motion::Vec3 p = j == 0 ? pose.root_translation_m : w.positions_m[j] - w.positions_m[0];
    motion::Quat q = pose.local_rotations[j];
    // The heading frame's root values are sign-free (heading_rad picks the swing with w >= 0 for
    // the root as given): negating the root first would negate its swing.
    if (signs == RotationSigns::kHemisphere && q.w < 0 && !(heading_frame && j == 0)) q = motion::negated(q);
    if (heading_frame && j > 0) p = motion::rotate(unturn, p);
    if (heading_frame && j == 0) {
      const motion::Quat swing = unturn * q;  // y part 0 (up to rounding), w >= 0
      q = {swing.x, std::sin(heading), swing.z, std::cos(heading)};
    }
    float* o = v.data() + kKeyPosePerJoint * j;
    o[0] = static_cast<float>(p.x);
    o[1] = static_cast<float>(p.y);
    o[2] = static_cast<float>(p.z);
    o[3] = static_cast<float>(q.x);
    o[4] = static_cast<float>(q.y);
    o[5] = static_cast<float>(q.z);
    o[6] = static_cast<float>(q.w);
  }
  return v;
}

motion::Pose decode_key_pose(const KeyPoseVector& v, KeyPoseFrame frame) {
  motion::Pose pose;
  auto fin = [](float x) { return std::isfinite(x) ? static_cast<double>(x) : 0.0; };
  pose.root_translation_m = {fin(v[0]), fin(v[1]), fin(v[2])};
  for (int j = 0; j < kNumJoints; ++j) {
    const float* o = v.data() + kKeyPosePerJoint * j;
    motion::Quat q{fin(o[3]), fin(o[4]), fin(o[5]), fin(o[6])};
    if (frame == KeyPoseFrame::kHeading && j == 0) {
      const double s = q.y, c = q.w;
      const double heading = s * s + c * c > 1e-24 ? std::atan2(s, c) : 0.0;
      const double r2 = q.x * q.x + q.z * q.z;
      const motion::Quat swing{q.x, 0, q.z, std::sqrt(std::max(0.0, 1 - r2))};
      q = twist_y(heading) * swing;
    }
    const double n = motion::norm(q);
    pose.local_rotations[j] = n > 1e-12 ? motion::Quat{q.x / n, q.y / n, q.z / n, q.w / n} : motion::Quat{};
  }
  return pose;
}

CurveParamVector encode_curve_params(const SegmentParams& segment) {
  CurveParamVector v;
  for (int c = 0; c < kNumCurves; ++c) {
    const curves::TcbParams& p = segment[static_cast<std::size_t>(c)];
    float* o = v.data() + c * kParamsPerCurve;
    o[0] = static_cast<float>(p.tension);
    o[1] = static_cast<float>(p.continuity);
    o[2] = static_cast<float>(p.bias);
    o[3] = static_cast<float>(p.u1);
    o[4] = static_cast<float>(p.d1);
    o[5] = static_cast<float>(p.u2);
    o[6] = static_cast<float>(p.d2);
  }
  return v;
}

SegmentParams decode_curve_params(const CurveParamVector& v) {
  SegmentParams segment;
  for (int c = 0; c < kNumCurves; ++c) {
    const float* p = v.data() + c * kParamsPerCurve;
    segment[static_cast<std::size_t>(c)] = {p[0], p[1], p[2], p[3], p[4], p[5], p[6]};
  }
  return segment;
}

void sanitize_curve_params(CurveParamVector& p) {
  for (int c = 0; c < kNumCurves; ++c) {
    float* k = p.data() + kParamsPerCurve * c;  // t, c, b, u1, d1, u2, d2
    for (int i : {0, 1, 2}) k[i] = std::isfinite(k[i]) ? std::clamp(k[i], -1.0f, 1.0f) : 0.0f;
    for (int i : {4, 6}) k[i] = std::isfinite(k[i]) ? k[i] : 0.0f;
    float u1 = std::isfinite(k[3]) ? k[3] : 1.0f / 3, u2 = std::isfinite(k[5]) ? k[5] : 2.0f / 3;
    u1 = std::clamp(u1, kMinU, 1 - 2 * kMinU);
    u2 = std::clamp(u2, u1 + kMinU, 1 - kMinU);
    k[3] = u1;
    k[5] = u2;
  }
}

std::vector<FrameFeatures> windowed_frame_features(const std::vector<FrameFeatures>& framewise,
                                                   double frame_rate_hz, double start_s, int64_t num_frames,
                                                   double out_fps, double window_s) {
  const int64_t n_in = static_cast<int64_t>(framewise.size());
  std::vector<FrameFeatures> out(static_cast<size_t>(std::max<int64_t>(num_frames, 0)));
  const double half = window_s / 2;
  for (int64_t k = 0; k < num_frames; ++k) {
    const double tc = start_s + k / out_fps;
    const int64_t i0 = std::max<int64_t>(0, static_cast<int64_t>(std::ceil((tc - half) * frame_rate_hz)));
    const int64_t i1 = std::min<int64_t>(n_in - 1, static_cast<int64_t>(std::floor((tc + half) * frame_rate_hz)));
    FrameFeatures acc{};
    double wsum = 0;
    for (int64_t i = i0; i <= i1; ++i) {
      // ref: Hamming window 0.54 + 0.46 cos(2 pi x / window), x = time from the centre.
      const double x = i / frame_rate_hz - tc;
      const double w = 0.54 + 0.46 * std::cos(2 * M_PI * x / window_s);
      for (int d = 0; d < audio::kFrameFeatureDim; ++d) acc[d] += static_cast<float>(w * framewise[i][d]);
      wsum += w;
    }
    if (wsum > 0) {
      for (auto& a : acc) a = static_cast<float>(a / wsum);
    } else {
      const int64_t i = std::clamp<int64_t>(std::llround(tc * frame_rate_hz), 0, n_in - 1);
      acc = framewise[i];
    }
    out[k] = acc;
  }
  return out;
}

std::vector<FrameFeatures> curve_to_frames_features(const std::vector<FrameFeatures>& framewise,
                                                    double frame_rate_hz, double duration_s,
                                                    double out_fps, double window_s) {
  if (framewise.empty()) throw input_error("curve_to_frames_features: no framewise features");
  if (!(frame_rate_hz > 0) || !(out_fps > 0) || !(window_s > 0) || !(duration_s >= 0) ||
      !std::isfinite(duration_s))
    throw input_error("curve_to_frames_features: rates, window and duration must be positive");
  const int64_t n_out = static_cast<int64_t>(std::floor(duration_s * out_fps)) + 1;
  return windowed_frame_features(framewise, frame_rate_hz, 0.0, n_out, out_fps, window_s);
}

std::vector<float> noise_values(std::uint64_t seed, int dim) {
  // ref: splitmix64 (Steele, Lea, Flood 2014); Box-Muller transform (1958).
  std::uint64_t s = seed;
  auto next = [&s]() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  auto uniform = [&]() { return (static_cast<double>(next() >> 11) + 0.5) * (1.0 / 9007199254740992.0); };
  std::vector<float> v(static_cast<size_t>(std::max(dim, 0)));
  for (int i = 0; i < dim; i += 2) {
    const double r = std::sqrt(-2.0 * std::log(uniform())), th = 2.0 * M_PI * uniform();
    v[i] = static_cast<float>(r * std::cos(th));
    if (i + 1 < dim) v[i + 1] = static_cast<float>(r * std::sin(th));
  }
  return v;
}

std::vector<float> skeleton_adjacency() {
  const auto& sk = motion::smpl_skeleton();
  std::vector<double> a(kNumJoints * kNumJoints, 0.0);
  for (int j = 0; j < kNumJoints; ++j) {
    a[j * kNumJoints + j] = 1;
    if (sk.parents[j] != motion::kNoParent) {
      a[j * kNumJoints + sk.parents[j]] = 1;
      a[sk.parents[j] * kNumJoints + j] = 1;
    }
  }
  std::vector<double> deg(kNumJoints, 0.0);
  for (int i = 0; i < kNumJoints; ++i)
    for (int j = 0; j < kNumJoints; ++j) deg[i] += a[i * kNumJoints + j];
  std::vector<float> out(a.size());
  for (int i = 0; i < kNumJoints; ++i)
    for (int j = 0; j < kNumJoints; ++j)
      out[i * kNumJoints + j] = static_cast<float>(a[i * kNumJoints + j] / std::sqrt(deg[i] * deg[j]));
  return out;
}

double floored_feature_std(double variance, double mean_magnitude) {
  return std::max(std::sqrt(variance), 1e-3 * mean_magnitude + 1e-6);
}

void standardise_over_song(float* x, std::int64_t n, int dim, int standardised_dims) {
  if (n <= 0) return;
  for (int k = 0; k < std::min(dim, standardised_dims); ++k) {
    double sum = 0, sq = 0, mag = 0;
    for (std::int64_t i = 0; i < n; ++i) {
      const double v = x[i * dim + k];
      sum += v;
      sq += v * v;
      mag += std::abs(v);
    }
    const double mean = sum / static_cast<double>(n);
    const double var = std::max(0.0, sq / static_cast<double>(n) - mean * mean);
    const double sd = floored_feature_std(var, mag / static_cast<double>(n));
    for (std::int64_t i = 0; i < n; ++i) x[i * dim + k] = static_cast<float>((x[i * dim + k] - mean) / sd);
  }
}

}  // namespace df::model

#include "curves/tcb.h"

#include <algorithm>
#include <cstring>
#include <sstream>

#include "base/error.h"

namespace df::curves {

namespace {

constexpr double kMergeGap_s = 1e-9;

const char* kParamNames[kNumParams] = {"tension", "continuity", "bias", "u1", "d1", "u2", "d2"};

}  // namespace

std::string curve_name(int curve) {
  static const char* axes[] = {"x", "y", "z", "w"};
  if (curve < 0 || curve >= kNumCurves) return "curve " + std::to_string(curve);
  if (curve < 3) return std::string("root_translation.") + axes[curve];
  const int j = (curve - 3) / 4, c = (curve - 3) % 4;
  return std::string(motion::smpl_skeleton().names[j]) + ".rotation." + axes[c];
}

namespace {
// The pulse beat interval holding t, or -1 outside [first, last] pulse beat (w(t) = t there).
int pulse_interval(const std::vector<double>& b, double t) {
  if (b.size() < 3 || !(t > b.front()) || !(t < b.back())) return -1;
  return static_cast<int>(std::upper_bound(b.begin(), b.end(), t) - b.begin()) - 1;
}
constexpr double kTwoPi = 6.283185307179586476925286766559;

// The ease of the first interval: g(u) = -12 u^2 + 28 u^3 - 15 u^4, the quartic with g(0) = 0,
// g'(0) = 0 (the clock's rate 1 and flat, as before the pulse), g(1) = 1, g'(1) = 0 (cos(2 pi u)
// at the next beat) and integral 0 over [0, 1] (the interval's duration kept); G its integral
// from 0, G(1) = 0. The last interval is its mirror image.
double ease_in(double u) { return u * u * (-12 + u * (28 - 15 * u)); }
double ease_in_integral(double u) { return u * u * u * (-4 + u * (7 - 3 * u)); }

// The interval i's phase u, the pulse's shape g(u) and its integral (ends eased in and out).
struct PulsePhase {
  double b = 0, L = 0, u = 0, g = 0, G = 0;
};
PulsePhase pulse_phase(const std::vector<double>& beats, int i, double t) {
  PulsePhase p;
  p.b = beats[static_cast<size_t>(i)];
  p.L = beats[static_cast<size_t>(i) + 1] - p.b;
  p.u = (t - p.b) / p.L;
  const int last = static_cast<int>(beats.size()) - 2;
  if (i == 0) {
    p.g = ease_in(p.u), p.G = ease_in_integral(p.u);
  } else if (i == last) {
    p.g = ease_in(1 - p.u), p.G = -ease_in_integral(1 - p.u);
  } else {
    p.g = std::cos(kTwoPi * p.u), p.G = std::sin(kTwoPi * p.u) / kTwoPi;
  }
  return p;
}
}  // namespace

double BeatPulse::curve_time_s(double time_s) const {
  const int i = active() ? pulse_interval(beat_times_s, time_s) : -1;
  if (i < 0) return time_s;
  const PulsePhase p = pulse_phase(beat_times_s, i, time_s);
  return p.b + p.L * (p.u - depth * p.G);
}

double BeatPulse::curve_rate(double time_s) const {
  const int i = active() ? pulse_interval(beat_times_s, time_s) : -1;
  if (i < 0) return 1;
  return 1 - depth * pulse_phase(beat_times_s, i, time_s).g;
}

std::string RawCurves::validation_error() const {
  std::ostringstream os;
  const int n = num_keys();
  if (n < 2) {
    os << "needs at least 2 beats, has " << n;
    return os.str();
  }
  for (int k = 0; k < n; ++k) {
    const double t = beat_times_s[k];
    if (!std::isfinite(t) || t < 0) {
      os << "beat " << k << " time " << t << " is not a finite time >= 0";
      return os.str();
    }
    if (k > 0 && !(t > beat_times_s[k - 1])) {
      os << "beat times are not strictly increasing at beat " << k << " (" << beat_times_s[k - 1]
         << " s then " << t << " s)";
      return os.str();
    }
  }
  if (static_cast<int>(key_poses.size()) != n) {
    os << key_poses.size() << " key poses for " << n << " beats";
    return os.str();
  }
  if (num_segments() != n - 1) {
    os << num_segments() << " segments for " << n << " beats (needs " << n - 1 << ")";
    return os.str();
  }
  if (!segment_keys.empty() && static_cast<int>(segment_keys.size()) != n - 1) {
    os << segment_keys.size() << " segment keys for " << n - 1 << " segments";
    return os.str();
  }
  for (int k = 0; k < n; ++k) {
    const auto& p = key_poses[k];
    if (!motion::is_finite(p.root_translation_m)) {
      os << "key pose " << k << ": root translation is not finite";
      return os.str();
    }
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const auto& q = p.local_rotations[j];
      if (!motion::is_finite(q) || std::abs(motion::norm(q) - 1.0) > 1e-3) {
        os << "key pose " << k << ": " << motion::smpl_skeleton().names[j]
           << " rotation is not a unit quaternion";
        return os.str();
      }
    }
  }
  for (int k = 0; k + 1 < n; ++k) {
    for (int c = 0; c < kNumCurves; ++c) {
      const TcbParams& p = segments[k][c];
      const double vals[kNumParams] = {p.tension, p.continuity, p.bias, p.u1, p.d1, p.u2, p.d2};
      auto where = [&](int i) {
        std::ostringstream w;
        w << "segment " << k << " " << curve_name(c) << ": " << kParamNames[i] << " " << vals[i];
        return w.str();
      };
      for (int i = 0; i < kNumParams; ++i) {
        if (!std::isfinite(vals[i])) return where(i) + " is not finite";
      }
      for (int i = 0; i < 3; ++i) {
        if (vals[i] < -1.0 || vals[i] > 1.0) return where(i) + " is outside [-1, 1]";
      }
      if (p.u1 < kKnotMargin) return where(3) + " is below the knot margin 0.01";
      if (p.u2 > 1.0 - kKnotMargin) return where(5) + " is above 1 - the knot margin 0.01";
      if (p.u2 - p.u1 < kKnotMargin) {
        return where(5) + " is not above u1 " + std::to_string(p.u1) + " by the knot margin 0.01";
      }
    }
  }
  if (!(pulse.depth >= 0 && pulse.depth <= kMaxPulseDepth)) {
    os << "pulse depth " << pulse.depth << " is outside [0, " << kMaxPulseDepth << "]";
    return os.str();
  }
  const auto& pb = pulse.beat_times_s;
  for (size_t k = 0; k < pb.size(); ++k) {
    if (!std::isfinite(pb[k]) || pb[k] < 0 || (k > 0 && !(pb[k] > pb[k - 1]))) {
      os << "pulse beat " << k << " time " << pb[k] << " is not a finite time >= 0 after the one before";
      return os.str();
    }
  }
  if (!pb.empty() && (pb.front() < beat_times_s.front() || pb.back() > beat_times_s.back())) {
    os << "pulse beats " << pb.front() << " .. " << pb.back() << " s reach outside the key poses' " << beat_times_s.front()
       << " .. " << beat_times_s.back() << " s";
    return os.str();
  }
  if (pulse.depth > 0 && pb.size() < 3) {
    os << "a pulse of depth " << pulse.depth << " needs at least 3 pulse beats, has " << pb.size();
    return os.str();
  }
  return {};
}

void RawCurves::validate(const std::string& source) const {
  const std::string e = validation_error();
  if (!e.empty()) throw input_error(source, ": invalid curves: ", e);
}

std::uint64_t segment_fingerprint(const RawCurves& raw, int segment) {
  std::uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a 64 offset basis
  auto add = [&h](double x) {
    std::uint64_t bits;
    static_assert(sizeof bits == sizeof x);
    std::memcpy(&bits, &x, sizeof bits);
    for (int b = 0; b < 8; ++b) {
      h ^= (bits >> (8 * b)) & 0xffu;
      h *= 0x100000001b3ull;  // FNV-1a 64 prime
    }
  };
  const size_t s = static_cast<size_t>(segment);
  add(raw.beat_times_s.at(s));
  add(raw.beat_times_s.at(s + 1));
  for (size_t k : {s, s + 1})
    for (double v : pose_to_values(raw.key_poses.at(k))) add(v);
  return h;
}

void stamp_segment_keys(RawCurves& raw) {
  raw.segment_keys.resize(raw.segments.size());
  for (int s = 0; s < raw.num_segments(); ++s) raw.segment_keys[static_cast<size_t>(s)] = segment_fingerprint(raw, s);
}

bool segment_unchanged(const RawCurves& raw, int segment) {
  if (raw.segment_keys.size() != raw.segments.size() || segment < 0 || segment >= raw.num_segments()) return false;
  return raw.segment_keys[static_cast<size_t>(segment)] == segment_fingerprint(raw, segment);
}

std::array<double, kNumCurves> pose_to_values(const motion::Pose& pose) {
  std::array<double, kNumCurves> v{};
  v[0] = pose.root_translation_m.x;
  v[1] = pose.root_translation_m.y;
  v[2] = pose.root_translation_m.z;
  for (int j = 0; j < motion::kNumJoints; ++j) {
    const auto& q = pose.local_rotations[j];
    v[rotation_curve(j, 0)] = q.x;
    v[rotation_curve(j, 1)] = q.y;
    v[rotation_curve(j, 2)] = q.z;
    v[rotation_curve(j, 3)] = q.w;
  }
  return v;
}

motion::Pose values_to_pose(const std::array<double, kNumCurves>& v) {
  motion::Pose p;
  p.root_translation_m = {v[0], v[1], v[2]};
  for (int j = 0; j < motion::kNumJoints; ++j) {
    p.local_rotations[j] = motion::normalized(motion::Quat{
        v[rotation_curve(j, 0)], v[rotation_curve(j, 1)], v[rotation_curve(j, 2)],
        v[rotation_curve(j, 3)]});
  }
  return p;
}

std::vector<double> canonical_key_values(const std::vector<motion::Pose>& key_poses) {
  const int n = static_cast<int>(key_poses.size());
  std::vector<double> out(static_cast<size_t>(kNumCurves) * n);
  std::vector<motion::Quat> q(n);
  for (int k = 0; k < n; ++k) {
    out[0 * n + k] = key_poses[k].root_translation_m.x;
    out[1 * n + k] = key_poses[k].root_translation_m.y;
    out[2 * n + k] = key_poses[k].root_translation_m.z;
  }
  for (int j = 0; j < motion::kNumJoints; ++j) {
    for (int k = 0; k < n; ++k) q[k] = key_poses[k].local_rotations[j];
    motion::canonicalize_signs(q);  // ref: docs/DESIGN.md §2, ../shared/docs/SPECS.md §3.6
    for (int k = 0; k < n; ++k) {
      out[static_cast<size_t>(rotation_curve(j, 0)) * n + k] = q[k].x;
      out[static_cast<size_t>(rotation_curve(j, 1)) * n + k] = q[k].y;
      out[static_cast<size_t>(rotation_curve(j, 2)) * n + k] = q[k].z;
      out[static_cast<size_t>(rotation_curve(j, 3)) * n + k] = q[k].w;
    }
  }
  return out;
}

Curves::Curves(const RawCurves& raw) : raw_(raw) {
  raw_.validate("curves");
  const int n = raw_.num_keys(), ns = raw_.num_segments();
  key_values_ = canonical_key_values(raw_.key_poses);
  knots_.resize(static_cast<size_t>(ns) * kNumCurves);
  const auto& tau = raw_.beat_times_s;
  for (int k = 0; k < ns; ++k) {
    for (int c = 0; c < kNumCurves; ++c) {
      NeighbourKnotT<double> prev, next;
      if (k > 0) {
        const TcbParams& q = raw_.segments[k - 1][c];
        prev.present = true;
        prev.time = tau[k - 1] + (tau[k] - tau[k - 1]) * q.u2;
        prev.value = lerp_value(key_value(c, k - 1), key_value(c, k), q.u2) + q.d2;
      }
      if (k + 1 < ns) {
        const TcbParams& q = raw_.segments[k + 1][c];
        next.present = true;
        next.time = tau[k + 1] + (tau[k + 2] - tau[k + 1]) * q.u1;
        next.value = lerp_value(key_value(c, k + 1), key_value(c, k + 2), q.u1) + q.d1;
      }
      knots_[static_cast<size_t>(k) * kNumCurves + c] =
          segment_knots(tau[k], tau[k + 1], key_value(c, k), key_value(c, k + 1),
                        raw_.segments[k][c], prev, next);
    }
  }
  (void)n;
}

int Curves::segment_of(double time_s) const {
  const auto& tau = raw_.beat_times_s;
  const auto it = std::upper_bound(tau.begin(), tau.end(), time_s);
  int k = static_cast<int>(it - tau.begin()) - 1;
  return std::clamp(k, 0, raw_.num_segments() - 1);
}

double Curves::value(int curve, double time_s) const {
  const double t = std::clamp(raw_.pulse.curve_time_s(time_s), start_s(), end_s());
  const SegmentKnots& s = knots(segment_of(t), curve);
  return hermite_piece(s, piece_of(s, t), t);
}

namespace {
// d/dt of the Hermite piece (ref: glTF 2.0 Appendix C, differentiated).
double hermite_derivative(const SegmentKnots& s, int i, double t) {
  const double h = s.time[i + 1] - s.time[i];
  const double u = (t - s.time[i]) / h;
  const double u2 = u * u;
  return ((6 * u2 - 6 * u) * s.value[i] + h * (3 * u2 - 4 * u + 1) * s.out_tan[i] +
          (6 * u - 6 * u2) * s.value[i + 1] + h * (3 * u2 - 2 * u) * s.in_tan[i]) /
         h;
}
}  // namespace

double Curves::derivative(int curve, double time_s) const {
  const double t = std::clamp(raw_.pulse.curve_time_s(time_s), start_s(), end_s());
  const SegmentKnots& s = knots(segment_of(t), curve);
  return hermite_derivative(s, piece_of(s, t), t) * raw_.pulse.curve_rate(time_s);
}

motion::Pose Curves::pose_at(double time_s) const {
  const double t = std::clamp(raw_.pulse.curve_time_s(time_s), start_s(), end_s());
  const int k = segment_of(t);
  std::array<double, kNumCurves> v;
  for (int c = 0; c < kNumCurves; ++c) {
    const SegmentKnots& s = knots(k, c);
    v[c] = hermite_piece(s, piece_of(s, t), t);
  }
  return values_to_pose(v);
}

motion::MotionClip Curves::sample(double fps) const {
  if (!std::isfinite(fps) || fps <= 0) throw usage_error("sampling rate ", fps, " fps is not > 0");
  motion::MotionClip clip;
  clip.fps = fps;
  const long count = static_cast<long>(std::floor(end_s() * fps + 1e-9)) + 1;
  clip.frames.reserve(count);
  for (long f = 0; f < count; ++f) clip.frames.push_back(pose_at(f / fps));
  return clip;
}

namespace {

// One key of one component: in-tangent, value, out-tangent.
struct ComponentKey {
  double in = 0, value = 0, out = 0;
};

// The key of `curve` at time t inside segment k: its own knot's data when t is one of its knots,
// else the value and derivative of the piece that holds t.
ComponentKey component_key(const Curves& curves, int k, int curve, double t, double tol_s) {
  const SegmentKnots& s = curves.knots(k, curve);
  const int ns = curves.raw().num_segments();
  for (int i = 0; i < 4; ++i) {
    if (std::abs(t - s.time[i]) <= tol_s) {
      ComponentKey key;
      key.value = s.value[i];
      if (i == 0) {
        key.in = k > 0 ? curves.knots(k - 1, curve).in_tan[2] : 0.0;
        key.out = s.out_tan[0];
      } else if (i == 3) {
        key.in = s.in_tan[2];
        key.out = k + 1 < ns ? curves.knots(k + 1, curve).out_tan[0] : 0.0;
      } else {
        key.in = s.in_tan[i - 1];
        key.out = s.out_tan[i];
      }
      return key;
    }
  }
  const int piece = piece_of(s, t);
  ComponentKey key;
  key.value = hermite_piece(s, piece, t);
  key.in = key.out = hermite_derivative(s, piece, t);
  return key;
}

// A time as single precision holds it.
double to_float_time(double t) { return static_cast<double>(static_cast<float>(t)); }
// Tolerance for matching a (possibly float-rounded) key time to a knot.
double match_tolerance(double t, bool float_times) {
  if (!float_times) return kMergeGap_s;
  const float f = static_cast<float>(t);
  return 2.0 * (static_cast<double>(std::nextafter(f, INFINITY)) - f) + kMergeGap_s;
}

// Key times of a track whose components are the curves [first, first + count): every knot of
// every component, merged within kMergeGap_s (or, with float_times, rounded to single precision
// and merged when equal). Returns (time, segment) pairs.
std::vector<std::pair<double, int>> track_times(const Curves& curves, int first, int count,
                                                bool float_times) {
  std::vector<std::pair<double, int>> out;
  const int ns = curves.raw().num_segments();
  std::vector<double> inner;
  for (int k = 0; k < ns; ++k) {
    out.emplace_back(curves.raw().beat_times_s[k], k);
    inner.clear();
    for (int c = first; c < first + count; ++c) {
      inner.push_back(curves.knots(k, c).time[1]);
      inner.push_back(curves.knots(k, c).time[2]);
    }
    std::sort(inner.begin(), inner.end());
    for (double t : inner) {
      if (t - out.back().first > kMergeGap_s && curves.raw().beat_times_s[k + 1] - t > kMergeGap_s) {
        out.emplace_back(t, k);
      }
    }
  }
  out.emplace_back(curves.raw().beat_times_s.back(), ns - 1);
  if (float_times) {
    std::vector<std::pair<double, int>> rounded;
    for (const auto& [t, k] : out) {
      const double f = to_float_time(t);
      if (rounded.empty() || f > rounded.back().first) rounded.emplace_back(f, k);
    }
    out.swap(rounded);
  }
  return out;
}

// to_keyframes with a pulse. Per track: a key at every knot of its components (track_times, at
// the time the pulse plays it: w(t) = knot, by bisection, w being increasing) with the knot's in-
// and out-tangents, and every 1 / kPulseKeyFps s between (not within an eighth of a step of a
// knot) with the value and derivative there (cubic_track: tangents times the clock's rate). Within
// a piece the played curve is a cubic of the smooth w(t), so the Hermite pieces between keys err
// by about h^4 / 384 times its fourth derivative.
double pulse_time_of(const BeatPulse& p, double curve_time_s, double lo, double hi) {
  for (int i = 0; i < 80 && hi - lo > 1e-13; ++i) {
    const double mid = (lo + hi) / 2;
    (p.curve_time_s(mid) < curve_time_s ? lo : hi) = mid;
  }
  return (lo + hi) / 2;
}

std::vector<std::pair<double, int>> pulse_track_times(const Curves& curves, int first, int count, bool float_times) {
  const BeatPulse& pulse = curves.raw().pulse;
  std::vector<std::pair<double, int>> keys;  // (time, segment)
  for (const auto& [tau, k] : track_times(curves, first, count, false)) {
    // Outside the pulse's span the clock is t (and w maps the span onto itself).
    const auto& pb = pulse.beat_times_s;
    const double t = tau <= pb.front() || tau >= pb.back() ? tau : pulse_time_of(pulse, tau, pb.front(), pb.back());
    const double tf = float_times ? to_float_time(t) : t;
    if (keys.empty() || tf > keys.back().first) keys.emplace_back(tf, k);
  }
  const double step = 1 / Curves::kPulseKeyFps, gap = step / 8;
  std::vector<std::pair<double, int>> out;
  size_t next = 0;
  for (long f = static_cast<long>(std::ceil(curves.start_s() / step)); f * step < curves.end_s(); ++f) {
    const double t = float_times ? to_float_time(f * step) : f * step;
    while (next < keys.size() && keys[next].first <= t + gap) out.push_back(keys[next++]);
    if ((out.empty() || t - out.back().first > gap) && (next == keys.size() || keys[next].first - t > gap))
      out.emplace_back(t, curves.segment_of(pulse.curve_time_s(t)));
  }
  while (next < keys.size()) out.push_back(keys[next++]);
  return out;
}

// One CUBICSPLINE track of the components [first, first + N) with a key at each (time, segment)
// of `times`: each component's key (component_key) at the curve time the clock plays there, its
// tangents times the clock's rate (without a pulse: the time itself, rate 1).
template <typename V, int N>
void cubic_track(const Curves& curves, int first, const std::vector<std::pair<double, int>>& times, bool float_times,
                 motion::Track<V>& tr) {
  const BeatPulse& pulse = curves.raw().pulse;
  tr.interpolation = motion::Interpolation::kCubicSpline;
  for (const auto& [t, k] : times) {
    const double tau = pulse.curve_time_s(t), rate = pulse.curve_rate(t);
    const double tol = match_tolerance(t, float_times);
    double in[N], v[N], out[N];
    for (int i = 0; i < N; ++i) {
      const ComponentKey c = component_key(curves, k, first + i, tau, tol);
      in[i] = c.in * rate, v[i] = c.value, out[i] = c.out * rate;
    }
    tr.times_s.push_back(t);
    if constexpr (N == 3) {
      tr.values.push_back({in[0], in[1], in[2]});
      tr.values.push_back({v[0], v[1], v[2]});
      tr.values.push_back({out[0], out[1], out[2]});
    } else {
      tr.values.push_back({in[0], in[1], in[2], in[3]});
      tr.values.push_back({v[0], v[1], v[2], v[3]});
      tr.values.push_back({out[0], out[1], out[2], out[3]});
    }
  }
  V zero{};
  if constexpr (N == 4) zero.w = 0;
  tr.values.front() = tr.values.back() = zero;  // ref: glTF 2.0 App. C: a_1 and b_n should be zero
}

}  // namespace

motion::Keyframes Curves::to_keyframes(bool float_times) const {
  auto times = [&](int first, int count) {
    return raw_.pulse.active() ? pulse_track_times(*this, first, count, float_times)
                               : track_times(*this, first, count, float_times);
  };
  motion::Keyframes kf;
  cubic_track<motion::Vec3, 3>(*this, 0, times(0, 3), float_times, kf.root_translation_m);
  for (int j = 0; j < motion::kNumJoints; ++j) {
    const int first = rotation_curve(j, 0);
    cubic_track<motion::Quat, 4>(*this, first, times(first, 4), float_times, kf.rotations[j]);
  }
  return kf;
}

std::array<TcbParams, kNumCurves> mirrored(const std::array<TcbParams, kNumCurves>& segment) {
  std::array<TcbParams, kNumCurves> m{};
  auto flip = [](TcbParams p) {
    p.d1 = -p.d1;
    p.d2 = -p.d2;
    return p;
  };
  m[root_curve(0)] = flip(segment[root_curve(0)]);
  m[root_curve(1)] = segment[root_curve(1)];
  m[root_curve(2)] = segment[root_curve(2)];
  for (int j = 0; j < motion::kNumJoints; ++j) {
    const int from = motion::mirror_joint(j);
    for (int c = 0; c < 4; ++c) {
      const TcbParams& p = segment[rotation_curve(from, c)];
      m[rotation_curve(j, c)] = (c == 1 || c == 2) ? flip(p) : p;  // (x, y, z, w) -> (x, -y, -z, w)
    }
  }
  return m;
}

}  // namespace df::curves

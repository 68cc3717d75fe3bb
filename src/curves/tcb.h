// Kochanek-Bartels (TCB) segment curves: DanceFormer's stage 2 output family (docs/DESIGN.md §4).
//
//   df::curves::RawCurves raw = ...;            // beats, key poses, 7 parameters per curve/segment
//   raw.validate("model output");               // throws df::input_error naming the problem
//   df::curves::Curves curves(raw);             // precomputed knots and tangents
//   df::motion::Pose p = curves.pose_at(12.5);  // any time, seconds
//   df::motion::MotionClip clip = curves.sample(30.0);
//   df::motion::Keyframes keys = curves.to_keyframes();  // CUBICSPLINE: exact (on a beat pulse within 0.2 mm)
//
// The 99 curves are the root translation (x, y, z, metres) and, per SMPL joint in SMPL order,
// the local rotation quaternion components (x, y, z, w): curve 3 + 4 * joint + component.
//
// Between key poses at beat times tau_k and tau_{k+1} (D = tau_{k+1} - tau_k), each curve is one
// 4-knot Kochanek-Bartels spline (ref: docs/DESIGN.md §4; paper "Stage 2: Parametric Motion Curve
// Prediction"):
//   K0 = (tau_k, v_k), K1 = (tau_k + u1 D, w1), K2 = (tau_k + u2 D, w2), K3 = (tau_{k+1}, v_{k+1}),
//   w1 = lerp(v_k, v_{k+1}, u1) + d1, w2 = lerp(v_k, v_{k+1}, u2) + d2, 0 < u1 < u2 < 1.
// Tangents are the non-uniform velocity form (ref: ../shared/docs/SPECS.md §3.2a, splines.KochanekBartels):
//   with D- / D+ the time steps to the previous / next knot, v- / v+ the chord velocities,
//   a = (1-T)(1+C)(1+B), b = (1-T)(1-C)(1-B), c = (1-T)(1-C)(1+B), d = (1-T)(1+C)(1-B):
//   outgoing x'+ = (a D+ v- + b D- v+) / (D- + D+), incoming x'- = (c D+ v- + d D- v+) / (D- + D+).
// At K1 and K2 the neighbours are the segment's own knots and its (T, C, B) apply. At a key shared
// by segments k-1 and k the neighbours are K2 of segment k-1 and K1 of segment k; the incoming
// tangent uses segment k-1's (T, C, B), the outgoing segment k's. At the first and last key the
// natural end condition (zero second derivative, ref: ../shared/docs/SPECS.md §3.3):
//   x'_end = 3 (x_1 - x_0) / (2 h) - x'_other / 2.
// Each piece between adjacent knots is a cubic Hermite with tangents in units per second
// (ref: glTF 2.0 Specification Appendix C):
//   p(s) = (2s^3-3s^2+1) x_i + h (s^3-2s^2+s) m_i + (-2s^3+3s^2) x_{i+1} + h (s^3-s^2) m_{i+1}.
// Continuity: C1 at K1 and K2 whenever the segment's continuity is 0; at a shared key C1 when both
// segments have continuity 0 and equal tension and bias (otherwise the tangent lengths differ).
// Quaternion curves are evaluated per component on sign-canonicalised keys and normalised per
// sample (ref: docs/DESIGN.md §2, §4; ../shared/docs/SPECS.md §3.6), as glTF CUBICSPLINE playback does.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "motion/clip.h"
#include "motion/keyframes.h"

namespace df::curves {

inline constexpr int kNumCurves = 3 + 4 * motion::kNumJoints;  // 99
inline constexpr int kNumParams = 7;
// Smallest allowed gap between knots, as a fraction of the segment: u1 >= kKnotMargin,
// u2 - u1 >= kKnotMargin, u2 <= 1 - kKnotMargin.
inline constexpr double kKnotMargin = 0.01;

// Curve index helpers.
inline constexpr int root_curve(int axis) { return axis; }                     // axis 0..2
inline constexpr int rotation_curve(int joint, int component) {                // x,y,z,w = 0..3
  return 3 + 4 * joint + component;
}
// "root_translation.x", "L_Hip.rotation.w", ...
std::string curve_name(int curve);

// The 7 parameters of one curve on one segment. T is double, or a dual number in the fitter.
template <typename T>
struct TcbParamsT {
  T tension{};     // [-1, 1]; +1: zero tangents (tight), -1: doubled (round)
  T continuity{};  // [-1, 1]; 0: C1 at the segment's knots
  T bias{};        // [-1, 1]; +1: post-shoot, -1: pre-shoot
  T u1{};          // knot 1 time as a fraction of the segment, (0, 1)
  T d1{};          // knot 1 value offset from the straight line between the keys (curve units)
  T u2{};          // knot 2 time fraction, u1 < u2 < 1
  T d2{};          // knot 2 value offset
};
using TcbParams = TcbParamsT<double>;

// Catmull-Rom-like defaults: t = c = b = 0, knots at thirds on the straight line.
inline TcbParams default_params() { return {0, 0, 0, 1.0 / 3.0, 0, 2.0 / 3.0, 0}; }

// The beat pulse of a dance ("slow in and slow out" on the beat; docs/CURVES.md "Beat pulse"):
// between consecutive pulse beats b_i < b_{i+1}, with L = b_{i+1} - b_i and u = (t - b_i) / L,
// the curves are played at the curve time
//   w(t) = b_i + L (u - depth / (2 pi) sin(2 pi u)),   w'(t) = 1 - depth cos(2 pi u),
// so that the motion slows to (1 - depth) of its speed at every pulse beat and speeds up to
// (1 + depth) halfway between, along the same path: the pose at each pulse beat and the time
// spent between two of them are unchanged (ref: Lasseter 1987, "Principles of traditional
// animation applied to 3D computer animation", SIGGRAPH, "slow in and slow out"). Before the
// first and after the last pulse beat, w(t) = t; in the first interval the pulse eases in, its
// cos(2 pi u) replaced by the quartic g(u) = -12 u^2 + 28 u^3 - 15 u^4 (g = g' = 0 at the first
// beat, g = 1, g' = 0 at the second, integral 0), and out in the last (g(1 - u)), so that the
// clock's rate is C1 everywhere (no kink of speed where the pulse starts or ends). Fewer than 3
// pulse beats: no pulse (w(t) = t). `generate` sets it on a coarse key grid, the
// pulse beats the music's (keys on every 2nd of them), so that the dance still marks every beat.
inline constexpr double kMaxPulseDepth = 0.9;  // w' >= 0.1: the motion never stops
struct BeatPulse {
  // Finite, strictly increasing, within the curves' [first, last] key time; >= 3 when depth > 0.
  // A key inside the pulse's span that is not a pulse beat is played where the clock puts it.
  std::vector<double> beat_times_s;
  double depth = 0;                  // [0, kMaxPulseDepth]; 0: no pulse (w(t) = t)
  bool active() const { return depth > 0 && beat_times_s.size() >= 3; }
  // w(t) and w'(t) above.
  double curve_time_s(double time_s) const;
  double curve_rate(double time_s) const;
};

// The whole dance as curves: the plain, validated structure between stages.
struct RawCurves {
  std::vector<double> beat_times_s;      // N >= 2, finite, >= 0, strictly increasing
  std::vector<motion::Pose> key_poses;   // N; unit rotations (norm 1 within 1e-3)
  // N - 1 segments, each the parameters of the 99 curves (index as above).
  std::vector<std::array<TcbParams, kNumCurves>> segments;
  // Optional (empty: unknown): per segment, the fingerprint (segment_fingerprint) of the two
  // beat times and key poses its parameters were made for. `generate` stamps its dance
  // (stamp_segment_keys); the JSON file carries them, so that `generate --keyposes` can tell the
  // segments whose keys were edited since from those it can keep (segment_unchanged).
  std::vector<std::uint64_t> segment_keys;
  // Optional (depth 0: none): the clock the curves are played on (BeatPulse). The key poses,
  // segments and fingerprints are those of the curve time.
  BeatPulse pulse;

  int num_keys() const { return static_cast<int>(beat_times_s.size()); }
  int num_segments() const { return static_cast<int>(segments.size()); }

  // Empty when valid, else the first problem, naming the field: fewer than 2 beats, beat times
  // not finite / negative / not increasing, key pose count or segment count mismatch (also of
  // segment_keys when it is not empty), a
  // non-finite or non-unit key pose, tension / continuity / bias outside [-1, 1], u1 / u2 not
  // ordered in (0, 1) with the margin kKnotMargin, d1 / d2 not finite, a pulse depth outside
  // [0, kMaxPulseDepth], pulse beats not finite / negative / not increasing, outside [first,
  // last beat], or fewer than 3 of them for a depth above 0.
  std::string validation_error() const;
  // Throws df::input_error("<source>: <problem>") when invalid.
  void validate(const std::string& source) const;
};

// FNV-1a (64 bit) over the IEEE-754 bytes (little-endian) of segment s's beat times tau_s,
// tau_{s+1}, then of key pose s and key pose s + 1, each as its 99 values (pose_to_values order:
// root x, y, z, then per joint the quaternion x, y, z, w). Any change of those numbers changes it.
std::uint64_t segment_fingerprint(const RawCurves& raw, int segment);
// Sets raw.segment_keys to the fingerprints of its current keys (every segment "made for" them).
void stamp_segment_keys(RawCurves& raw);
// Whether segment s still joins the keys its parameters were made for: segment_keys is present
// and its entry equals the fingerprint of the current keys.
bool segment_unchanged(const RawCurves& raw, int segment);

// ---- The segment maths, templated on the scalar (double or a forward-mode dual number). ----

// Knot times, values and tangents (units per second) of one curve on one segment.
template <typename T>
struct SegmentKnotsT {
  std::array<T, 4> time;     // K0..K3, seconds
  std::array<T, 4> value;    // curve units
  std::array<T, 3> out_tan;  // outgoing tangent at K0, K1, K2
  std::array<T, 3> in_tan;   // incoming tangent at K1, K2, K3
};
using SegmentKnots = SegmentKnotsT<double>;

// A neighbouring segment's inner knot (K2 of the previous segment, K1 of the next one).
template <typename T>
struct NeighbourKnotT {
  bool present = false;
  T time{};
  T value{};
};

template <typename T>
T lerp_value(double a, double b, const T& u) {
  return a + (b - a) * u;
}

// Velocity-form tangent at knot (t1, x1) with neighbours (t0, x0), (t2, x2).
// ref: ../shared/docs/SPECS.md §3.2a (splines.KochanekBartels, non-uniform notebook).
template <typename T>
void tcb_tangents(const T& t0, const T& x0, const T& t1, const T& x1, const T& t2, const T& x2,
                  const T& tension, const T& continuity, const T& bias, T* out_tan, T* in_tan) {
  const T dp = t1 - t0, dn = t2 - t1;
  const T vp = (x1 - x0) / dp, vn = (x2 - x1) / dn;
  const T omt = 1.0 - tension;
  const T inv = 1.0 / (dp + dn);
  const T wp = dn * vp * inv, wn = dp * vn * inv;  // ref: ../shared/docs/SPECS.md §3.2a weights
  if (out_tan) {
    const T a = omt * (1.0 + continuity) * (1.0 + bias);
    const T b = omt * (1.0 - continuity) * (1.0 - bias);
    *out_tan = a * wp + b * wn;
  }
  if (in_tan) {
    const T c = omt * (1.0 - continuity) * (1.0 + bias);
    const T d = omt * (1.0 + continuity) * (1.0 - bias);
    *in_tan = c * wp + d * wn;
  }
}

// Knots and tangents of one curve on segment [tau0, tau1] with key values v0, v1.
template <typename T>
SegmentKnotsT<T> segment_knots(double tau0, double tau1, double v0, double v1,
                               const TcbParamsT<T>& p, const NeighbourKnotT<T>& prev_k2,
                               const NeighbourKnotT<T>& next_k1) {
  SegmentKnotsT<T> s;
  const double dur = tau1 - tau0;
  s.time[0] = T(tau0);
  s.time[1] = tau0 + dur * p.u1;
  s.time[2] = tau0 + dur * p.u2;
  s.time[3] = T(tau1);
  s.value[0] = T(v0);
  s.value[1] = lerp_value(v0, v1, p.u1) + p.d1;  // ref: docs/DESIGN.md §4, w = lerp + d
  s.value[2] = lerp_value(v0, v1, p.u2) + p.d2;
  s.value[3] = T(v1);
  // Inner knots: the segment's own neighbours and (T, C, B).
  tcb_tangents(s.time[0], s.value[0], s.time[1], s.value[1], s.time[2], s.value[2], p.tension,
               p.continuity, p.bias, &s.out_tan[1], &s.in_tan[0]);
  tcb_tangents(s.time[1], s.value[1], s.time[2], s.value[2], s.time[3], s.value[3], p.tension,
               p.continuity, p.bias, &s.out_tan[2], &s.in_tan[1]);
  // K0: outgoing tangent with this segment's (T, C, B), or the natural end condition.
  if (prev_k2.present) {
    tcb_tangents(prev_k2.time, prev_k2.value, s.time[0], s.value[0], s.time[1], s.value[1],
                 p.tension, p.continuity, p.bias, &s.out_tan[0], static_cast<T*>(nullptr));
  } else {
    // ref: ../shared/docs/SPECS.md §3.3 (splines _natural_tangent)
    s.out_tan[0] = 1.5 * (s.value[1] - s.value[0]) / (s.time[1] - s.time[0]) - 0.5 * s.in_tan[0];
  }
  // K3: incoming tangent with this segment's (T, C, B), or the natural end condition.
  if (next_k1.present) {
    tcb_tangents(s.time[2], s.value[2], s.time[3], s.value[3], next_k1.time, next_k1.value,
                 p.tension, p.continuity, p.bias, static_cast<T*>(nullptr), &s.in_tan[2]);
  } else {
    s.in_tan[2] = 1.5 * (s.value[3] - s.value[2]) / (s.time[3] - s.time[2]) - 0.5 * s.out_tan[2];
  }
  return s;
}

// Cubic Hermite piece between knots i and i+1 at time t (ref: glTF 2.0 Appendix C).
template <typename T, typename Time>
T hermite_piece(const SegmentKnotsT<T>& s, int piece, const Time& t) {
  const T h = s.time[piece + 1] - s.time[piece];
  const T u = (t - s.time[piece]) / h;
  const T u2 = u * u, u3 = u2 * u;
  return (2.0 * u3 - 3.0 * u2 + 1.0) * s.value[piece] + h * (u3 - 2.0 * u2 + u) * s.out_tan[piece] +
         (3.0 * u2 - 2.0 * u3) * s.value[piece + 1] + h * (u3 - u2) * s.in_tan[piece];
}

inline double value_of(double x) { return x; }

// The piece (0, 1, 2) of a segment that holds time t (t clamped to the segment).
template <typename T>
int piece_of(const SegmentKnotsT<T>& s, double t) {
  if (t < value_of(s.time[1])) return 0;
  if (t < value_of(s.time[2])) return 1;
  return 2;
}

// ---- Evaluation of a whole RawCurves. ----

// Precomputed knots and tangents of every curve on every segment; evaluation at any time.
// Built from a RawCurves that is valid (the constructor calls validate("curves")).
// Quaternion keys are sign-canonicalised along the beats before use. Thread-safe for reads.
class Curves {
 public:
  explicit Curves(const RawCurves& raw);

  const RawCurves& raw() const { return raw_; }
  double start_s() const { return raw_.beat_times_s.front(); }
  double end_s() const { return raw_.beat_times_s.back(); }

  // The value of one curve at time t (seconds; clamped to [first beat, last beat]), played on
  // the pulse's clock (raw().pulse: the curve time w(t); t itself without a pulse).
  double value(int curve, double time_s) const;
  // Its derivative (units per second, d/dt of value(): the pulse's rate included); at a knot,
  // the outgoing one.
  double derivative(int curve, double time_s) const;
  // The pose at time t: root translation and normalised rotations (clamped like value()).
  motion::Pose pose_at(double time_s) const;
  // Frames at k / fps for k = 0 .. floor(last beat * fps): times before the first beat hold the
  // first key pose. Throws usage_error for fps not finite or <= 0.
  motion::MotionClip sample(double fps) const;
  // Keyframes with CUBICSPLINE tracks that reproduce the curves: a key at every knot of every
  // component of the track (the union of the component curves' knot times), in/out tangents in
  // units per second. Where a knot belongs to another component, a component's in and out
  // tangents are its derivative there (a cubic split at an interior point is still exactly a
  // Hermite pair). Rotation key values are the un-normalised component values (unit at the
  // beats, near unit elsewhere for fitted curves; the glTF validator allows 0.00769).
  // float_times = false: exact in double precision (knots closer than 1e-9 s merged).
  // float_times = true (what a glTF file, single-precision times, can hold): key times rounded
  // to single precision and merged when equal; a component's knot data is then used at the
  // rounded time, an error of about the knot's tangent jump times one float ulp of the time
  // (~1e-6 s at 20 s), well under 1e-5 in practice.
  // With a pulse (no longer a cubic in t): a key at every knot as above, at the time the pulse
  // plays it, and at every 1 / kPulseKeyFps s between, tangents times the clock's rate: within a
  // piece the played curve is a cubic of the smooth w(t), which the Hermite pieces between keys
  // follow to about h^4 / 384 times its fourth derivative (in the test, pulse beats 0.15-0.4 s
  // apart, 0.2 mm and 2e-4 of a quaternion component at most).
  motion::Keyframes to_keyframes(bool float_times = true) const;
  static constexpr double kPulseKeyFps = 60;

  // Knots and tangents of one curve on one segment.
  const SegmentKnots& knots(int segment, int curve) const {
    return knots_[static_cast<size_t>(segment) * kNumCurves + curve];
  }
  // The (canonicalised) key value of a curve at key k.
  double key_value(int curve, int key) const {
    return key_values_[static_cast<size_t>(curve) * raw_.num_keys() + key];
  }
  // The segment holding time t (clamped).
  int segment_of(double time_s) const;

 private:
  RawCurves raw_;
  std::vector<double> key_values_;  // [curve][key]
  std::vector<SegmentKnots> knots_;  // [segment][curve]
};

// The 99 key values of a pose (root x, y, z, then per joint the quaternion x, y, z, w).
std::array<double, kNumCurves> pose_to_values(const motion::Pose& pose);
// The pose from 99 values; the rotations are normalised.
motion::Pose values_to_pose(const std::array<double, kNumCurves>& values);

// One segment's parameters for the mirrored dance (motion::mirrored of every key pose): joint j's
// curves are those of motion::mirror_joint(j); the curves whose values change sign (root x,
// rotation components y and z) have their offsets d1, d2 negated; tension, continuity, bias and
// the knot times are unchanged (the knots move with the values).
std::array<TcbParams, kNumCurves> mirrored(const std::array<TcbParams, kNumCurves>& segment);

// Key values [curve][key] of key poses, quaternions sign-canonicalised along the keys.
std::vector<double> canonical_key_values(const std::vector<motion::Pose>& key_poses);

}  // namespace df::curves

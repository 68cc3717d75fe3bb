// curves/spline_offsets.h: the offsets of the natural cubic spline through the keys.
#include "curves/spline_offsets.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "base/error.h"
#include "curve_fixtures.h"
#include "motion/clip.h"

namespace {

using df::curves::RawCurves;

// Keys on y = f(t) for the root's x curve at uneven beat times; other curves constant.
RawCurves keys_on(double (*f)(double), int n) {
  RawCurves raw;
  double t = 0.3;
  for (int k = 0; k < n; ++k) {
    raw.beat_times_s.push_back(t);
    df::motion::Pose p;
    p.root_translation_m = {f(t), 0.9, 0};
    raw.key_poses.push_back(p);
    t += 0.4 + 0.2 * (k % 3);
  }
  raw.segments.assign(static_cast<size_t>(n - 1), {});
  for (auto& seg : raw.segments) seg.fill(df::curves::default_params());
  return raw;
}

TEST(SplineOffsets, AStraightLineHasNone) {
  const RawCurves raw = keys_on([](double t) { return 2 * t - 1; }, 9);
  for (const auto& seg : df::curves::spline_offsets(raw))
    for (const auto& c : seg) {
      EXPECT_NEAR(c[0], 0, 1e-12);
      EXPECT_NEAR(c[1], 0, 1e-12);
    }
}

// Inside (away from the natural ends) the spline through samples of a smooth function follows
// it: the offsets are the function's own bulge from the chord, within a few percent.
TEST(SplineOffsets, FollowASmoothFunctionsBulge) {
  const RawCurves raw = keys_on([](double t) { return std::sin(t); }, 24);
  const auto off = df::curves::spline_offsets(raw);
  double worst = 0, size = 0;
  for (int s = 6; s < 16; ++s) {
    const double t0 = raw.beat_times_s[s], t1 = raw.beat_times_s[s + 1];
    for (int i = 0; i < 2; ++i) {
      const double u = i == 0 ? 1.0 / 3 : 2.0 / 3;
      const double chord = std::sin(t0) + (std::sin(t1) - std::sin(t0)) * u;
      const double bulge = std::sin((t0 + u * (t1 - t0))) - chord;
      worst = std::max(worst, std::abs(off[s][0][i] - bulge));
      size = std::max(size, std::abs(bulge));
    }
  }
  EXPECT_GT(size, 0.01);
  EXPECT_LT(worst, 0.05 * size);
}

// The natural cubic spline solved independently: the full (N x N) system for the second
// derivatives by Gaussian elimination with partial pivoting, rows 0 and N-1 M = 0.
std::vector<double> dense_second_derivatives(const std::vector<double>& t, const std::vector<double>& y) {
  const size_t n = t.size();
  std::vector<std::vector<double>> a(n, std::vector<double>(n + 1, 0.0));
  a[0][0] = a[n - 1][n - 1] = 1;
  for (size_t k = 1; k + 1 < n; ++k) {
    const double h0 = t[k] - t[k - 1], h1 = t[k + 1] - t[k];
    a[k][k - 1] = h0;
    a[k][k] = 2 * (h0 + h1);
    a[k][k + 1] = h1;
    a[k][n] = 6 * ((y[k + 1] - y[k]) / h1 - (y[k] - y[k - 1]) / h0);
  }
  for (size_t c = 0; c < n; ++c) {
    size_t p = c;
    for (size_t r = c + 1; r < n; ++r)
      if (std::abs(a[r][c]) > std::abs(a[p][c])) p = r;
    std::swap(a[c], a[p]);
    for (size_t r = 0; r < n; ++r) {
      if (r == c) continue;
      const double f = a[r][c] / a[c][c];
      for (size_t k = c; k <= n; ++k) a[r][k] -= f * a[c][k];
    }
  }
  std::vector<double> m(n);
  for (size_t k = 0; k < n; ++k) m[k] = a[k][n] / a[k][k];
  return m;
}

// Random curves (uneven beats, random knot times): every curve's offsets equal the spline of the
// dense solve at that segment's own knots (quaternion curves on the sign-canonical key values).
TEST(SplineOffsets, EqualADenseSolveOfTheSplineAtEveryKnot) {
  std::mt19937 rng(5);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 12;
  const RawCurves raw = df::test::random_curves(rng, spec);
  const auto off = df::curves::spline_offsets(raw);
  const std::vector<double> values = df::curves::canonical_key_values(raw.key_poses);
  const int n = raw.num_keys();
  for (int c = 0; c < df::curves::kNumCurves; ++c) {
    const std::vector<double> y(values.begin() + static_cast<long>(c) * n, values.begin() + static_cast<long>(c + 1) * n);
    const auto m = dense_second_derivatives(raw.beat_times_s, y);
    for (int s = 0; s + 1 < n; ++s) {
      const double h = raw.beat_times_s[s + 1] - raw.beat_times_s[s];
      const auto& p = raw.segments[s][c];
      for (int i = 0; i < 2; ++i) {
        const double u = i == 0 ? p.u1 : p.u2, a = 1 - u;
        const double spline = a * y[s] + u * y[s + 1] + ((a * a * a - a) * m[s] + (u * u * u - u) * m[s + 1]) * h * h / 6;
        EXPECT_NEAR(off[s][c][i], spline - (y[s] + (y[s + 1] - y[s]) * u), 1e-10) << "segment " << s << " curve " << c;
      }
    }
  }
}

// Added then subtracted, the parameters come back; the offsets of a mirrored dance are the
// mirrored offsets (curves::mirrored: joints exchanged, the sign-changing curves' d negated).
TEST(SplineOffsets, RoundTripAndMirror) {
  std::mt19937 rng(7);
  const RawCurves orig = df::test::random_curves(rng);
  RawCurves raw = orig;
  df::curves::add_spline_offsets(raw, +1);
  bool changed = false;
  for (size_t s = 0; s < raw.segments.size(); ++s)
    for (int c = 0; c < df::curves::kNumCurves; ++c)
      changed = changed || std::abs(raw.segments[s][c].d1 - orig.segments[s][c].d1) > 1e-6;
  EXPECT_TRUE(changed);
  df::curves::add_spline_offsets(raw, -1);
  for (size_t s = 0; s < raw.segments.size(); ++s)
    for (int c = 0; c < df::curves::kNumCurves; ++c) {
      EXPECT_NEAR(raw.segments[s][c].d1, orig.segments[s][c].d1, 1e-12);
      EXPECT_NEAR(raw.segments[s][c].d2, orig.segments[s][c].d2, 1e-12);
    }
  // Mirror then shift = shift then mirror.
  RawCurves a = orig, b = orig;
  for (auto& p : a.key_poses) p = df::motion::mirrored(p);
  for (auto& seg : a.segments) seg = df::curves::mirrored(seg);
  df::curves::add_spline_offsets(a, -1);
  df::curves::add_spline_offsets(b, -1);
  for (auto& seg : b.segments) seg = df::curves::mirrored(seg);
  for (size_t s = 0; s < a.segments.size(); ++s)
    for (int c = 0; c < df::curves::kNumCurves; ++c) {
      EXPECT_NEAR(a.segments[s][c].d1, b.segments[s][c].d1, 1e-9) << s << " " << c;
      EXPECT_NEAR(a.segments[s][c].d2, b.segments[s][c].d2, 1e-9) << s << " " << c;
    }
}

TEST(SplineOffsets, RefusesMismatchedSizes) {
  RawCurves raw = keys_on([](double t) { return t; }, 4);
  raw.segments.pop_back();
  EXPECT_THROW(df::curves::spline_offsets(raw), df::Error);
}

}  // namespace

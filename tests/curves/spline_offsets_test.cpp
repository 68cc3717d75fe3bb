// curves/spline_offsets.h: the offsets of the natural cubic spline through the keys.
#include "curves/spline_offsets.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "curve_fixtures.h"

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

// Added then subtracted, the parameters come back; the curves with the added offsets pass through
// the spline at the inner knots, and its second derivative is continuous at the keys (C2 where
// T = C = B = 0 and the knots are where the spline puts them).
TEST(SplineOffsets, RoundTripAndTheCurvesFollowTheSpline) {
  std::mt19937 rng(5);
  const RawCurves orig = df::test::random_curves(rng);
  RawCurves raw = orig;
  df::curves::add_spline_offsets(raw, +1);
  const auto off = df::curves::spline_offsets(orig);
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
  // Neutral spline-relative offsets: the curve's inner knots lie on the spline.
  RawCurves neutral = orig;
  for (auto& seg : neutral.segments)
    for (auto& p : seg) p.d1 = p.d2 = 0;
  df::curves::add_spline_offsets(neutral, +1);
  const df::curves::Curves curves(neutral);
  for (int s = 0; s < neutral.num_segments(); ++s)
    for (int c : {0, 1, 2, df::curves::rotation_curve(3, 0)}) {
      const auto& p = neutral.segments[s][c];
      const double t0 = neutral.beat_times_s[s], t1 = neutral.beat_times_s[s + 1];
      const double line = curves.key_value(c, s) + (curves.key_value(c, s + 1) - curves.key_value(c, s)) * p.u1;
      EXPECT_NEAR(curves.value(c, t0 + p.u1 * (t1 - t0)), line + off[s][c][0], 1e-9) << s << " " << c;
    }
}

TEST(SplineOffsets, RefusesMismatchedSizes) {
  RawCurves raw = keys_on([](double t) { return t; }, 4);
  raw.segments.pop_back();
  EXPECT_THROW(df::curves::spline_offsets(raw), std::invalid_argument);
}

}  // namespace

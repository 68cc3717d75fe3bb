#include "curves/spline_offsets.h"

#include "base/error.h"

namespace df::curves {

std::vector<std::array<std::array<double, 2>, kNumCurves>> spline_offsets(const RawCurves& raw) {
  const int n = raw.num_keys();
  if (n < 2 || raw.num_segments() != n - 1 || static_cast<int>(raw.beat_times_s.size()) != n)
    throw internal_error("spline_offsets: ", n, " keys need as many beat times and ", n - 1, " segments (",
                         raw.beat_times_s.size(), ", ", raw.num_segments(), ")");
  const std::vector<double> values = canonical_key_values(raw.key_poses);
  const auto& tau = raw.beat_times_s;
  std::vector<std::array<std::array<double, 2>, kNumCurves>> out(static_cast<size_t>(n - 1));
  // The tridiagonal matrix depends on the times only: eliminate once (Thomas algorithm).
  std::vector<double> diag(n, 1.0), upper(n, 0.0), factor(n, 0.0);
  for (int k = 1; k + 1 < n; ++k) {
    const double h0 = tau[k] - tau[k - 1], h1 = tau[k + 1] - tau[k];
    factor[k] = k > 1 ? h0 / diag[k - 1] : 0;
    diag[k] = 2 * (h0 + h1) - factor[k] * upper[k - 1];
    upper[k] = h1;
  }
  std::vector<double> rhs(n), second(n);
  for (int c = 0; c < kNumCurves; ++c) {
    const double* y = values.data() + static_cast<size_t>(c) * n;
    for (int k = 1; k + 1 < n; ++k) {
      const double h0 = tau[k] - tau[k - 1], h1 = tau[k + 1] - tau[k];
      rhs[k] = 6 * ((y[k + 1] - y[k]) / h1 - (y[k] - y[k - 1]) / h0) - factor[k] * (k > 1 ? rhs[k - 1] : 0);
    }
    second[0] = second[n - 1] = 0;
    for (int k = n - 2; k >= 1; --k) second[k] = (rhs[k] - (k + 2 < n ? upper[k] * second[k + 1] : 0)) / diag[k];
    for (int s = 0; s + 1 < n; ++s) {
      const double h = tau[s + 1] - tau[s];
      const TcbParams& p = raw.segments[static_cast<size_t>(s)][static_cast<size_t>(c)];
      // Only the cubic part: S(u) - lerp(y_s, y_{s+1}, u).
      auto bulge = [&](double u) {
        const double a = 1 - u;
        return ((a * a * a - a) * second[s] + (u * u * u - u) * second[s + 1]) * h * h / 6;
      };
      out[static_cast<size_t>(s)][static_cast<size_t>(c)] = {bulge(p.u1), bulge(p.u2)};
    }
  }
  return out;
}

void add_spline_offsets(RawCurves& raw, double scale) {
  const auto off = spline_offsets(raw);
  for (size_t s = 0; s < off.size(); ++s)
    for (int c = 0; c < kNumCurves; ++c) {
      TcbParams& p = raw.segments[s][static_cast<size_t>(c)];
      p.d1 += scale * off[s][static_cast<size_t>(c)][0];
      p.d2 += scale * off[s][static_cast<size_t>(c)][1];
    }
}

}  // namespace df::curves

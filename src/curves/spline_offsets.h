// Inner-knot offsets measured from the natural cubic spline through the key poses, instead of
// from the straight line between two keys (docs/MODEL.md "Curve offsets").
//
//   df::curves::add_spline_offsets(raw, +1);  // spline-relative d1, d2 -> RawCurves' own (line-relative)
//   df::curves::add_spline_offsets(raw, -1);  // and back (the trainer's stage 2 targets)
//
// RawCurves keep d1, d2 relative to the straight line (curves/tcb.h). A stage 2 that regresses
// those offsets towards their mean (near zero) bends no segment, and the joints slow down at
// every key where the path turns. Measured from the C2 spline through the keys, the same
// neutral prediction follows a smooth path through the keys that does not stop at them.
//
// The spline: per curve, the natural cubic spline (second derivative zero at both ends) through
// the canonical key values (canonical_key_values) at the beat times, ref: R. L. Burden and
// J. D. Faires, "Numerical Analysis", 9th ed., §3.5 "Cubic Spline Interpolation", Algorithm 3.4
// (the tridiagonal system for the second derivatives M_k):
//   h_{k-1} M_{k-1} + 2 (h_{k-1} + h_k) M_k + h_k M_{k+1} = 6 ((y_{k+1} - y_k) / h_k - (y_k - y_{k-1}) / h_{k-1}),
//   M_0 = M_{N-1} = 0, h_k = tau_{k+1} - tau_k; on segment k at fraction u (A = 1 - u):
//   S(u) = A y_k + u y_{k+1} + ((A^3 - A) M_k + (u^3 - u) M_{k+1}) h_k^2 / 6.
// The offset at knot i of segment k is S(u_i) - lerp(y_k, y_{k+1}, u_i), at that segment's own
// knot times u1, u2 (per curve).
#pragma once

#include <array>
#include <vector>

#include "curves/tcb.h"

namespace df::curves {

// Per segment and curve, the spline's offsets from the straight line at the knots u1 and u2.
// Throws internal_error unless raw has N >= 2 keys, N beat times and N - 1 segments.
std::vector<std::array<std::array<double, 2>, kNumCurves>> spline_offsets(const RawCurves& raw);

// d1 += scale * (spline offset at u1), d2 likewise, on every segment and curve (sizes as above).
void add_spline_offsets(RawCurves& raw, double scale);

}  // namespace df::curves

// The block tridiagonal symmetric positive definite solver of the curve fitter's normal
// equations (7 x 7 blocks: one per beat segment, fit.h).
#pragma once

#include <array>
#include <vector>

namespace df::curves::detail {

using Block = std::array<double, 49>;  // row-major 7 x 7

// In-place Cholesky of a 7 x 7 SPD block (lower triangle, with 1 / l_jj on the diagonal);
// false when not positive definite.
bool cholesky7(Block& a);

// Solves the block tridiagonal SPD system (diag, upper) x = rhs by block Cholesky, upper[k] the
// block (k, k+1); x holds rhs on entry and the solution on return; false when not positive
// definite. diag is overwritten by its factors; w is workspace (no allocation per call once sized).
bool solve_block_tridiagonal(std::vector<Block>& diag, const std::vector<Block>& upper,
                             std::vector<double>& x, std::vector<Block>& w);

}  // namespace df::curves::detail

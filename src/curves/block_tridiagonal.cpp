#include "curves/block_tridiagonal.h"

#include <cmath>

namespace df::curves::detail {

bool cholesky7(Block& a) {
  for (int j = 0; j < 7; ++j) {
    double s = a[j * 7 + j];
    for (int k = 0; k < j; ++k) s -= a[j * 7 + k] * a[j * 7 + k];
    if (!(s > 0)) return false;
    const double inv_l = 1.0 / std::sqrt(s);
    a[j * 7 + j] = inv_l;  // reciprocal stored on the diagonal
    for (int i = j + 1; i < 7; ++i) {
      double t = a[i * 7 + j];
      for (int k = 0; k < j; ++k) t -= a[i * 7 + k] * a[j * 7 + k];
      a[i * 7 + j] = t * inv_l;
    }
  }
  return true;
}

namespace {

// Solves L y = b (forward) and L^T x = y (backward) for a factored block.
// The factor's diagonal holds the reciprocals 1 / l_ii (set by cholesky7).
void lower_solve(const Block& l, double* b) {
  for (int i = 0; i < 7; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i * 7 + k] * b[k];
    b[i] = s * l[i * 7 + i];
  }
}
void upper_solve(const Block& l, double* b) {
  for (int i = 6; i >= 0; --i) {
    double s = b[i];
    for (int k = i + 1; k < 7; ++k) s -= l[k * 7 + i] * b[k];
    b[i] = s * l[i * 7 + i];
  }
}

}  // namespace

// Solves the block tridiagonal SPD system (diag, upper) x = rhs by block Cholesky.
// ref: Golub & Van Loan, Matrix Computations, §4.5 (block tridiagonal LU, here symmetric).
// diag is overwritten by its factors; w is workspace (no allocation per call once sized).
bool solve_block_tridiagonal(std::vector<Block>& diag, const std::vector<Block>& upper,
                             std::vector<double>& x, std::vector<Block>& w) {
  const int n = static_cast<int>(diag.size());
  if (static_cast<int>(w.size()) < n) w.resize(n);  // w[k] = L_{k-1}^{-1} U_{k-1}, k >= 1
  for (int k = 0; k < n; ++k) {
    if (k > 0) {
      // w = L_{k-1}^{-1} U_{k-1}: solve column by column.
      Block& wk = w[k];
      for (int c = 0; c < 7; ++c) {
        double col[7];
        for (int r = 0; r < 7; ++r) col[r] = upper[k - 1][r * 7 + c];
        lower_solve(diag[k - 1], col);
        for (int r = 0; r < 7; ++r) wk[r * 7 + c] = col[r];
      }
      // S = D_k - w^T w.
      for (int i = 0; i < 7; ++i) {
        for (int j = 0; j <= i; ++j) {
          double s = 0;
          for (int r = 0; r < 7; ++r) s += wk[r * 7 + i] * wk[r * 7 + j];
          diag[k][i * 7 + j] -= s;
        }
      }
    }
    if (!cholesky7(diag[k])) return false;
    // Forward: y_k = L_k^{-1} (b_k - w_k^T y_{k-1}).
    double* b = &x[7 * k];
    if (k > 0) {
      const double* yp = &x[7 * (k - 1)];
      for (int i = 0; i < 7; ++i) {
        double s = 0;
        for (int r = 0; r < 7; ++r) s += w[k][r * 7 + i] * yp[r];
        b[i] -= s;
      }
    }
    lower_solve(diag[k], b);
  }
  for (int k = n - 1; k >= 0; --k) {
    double* b = &x[7 * k];
    if (k + 1 < n) {
      const double* xn = &x[7 * (k + 1)];
      for (int i = 0; i < 7; ++i) {
        double s = 0;
        for (int c = 0; c < 7; ++c) s += w[k + 1][i * 7 + c] * xn[c];
        b[i] -= s;
      }
    }
    upper_solve(diag[k], b);
  }
  return true;
}

}  // namespace df::curves::detail

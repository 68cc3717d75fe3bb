#include "eval/frechet.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "base/error.h"

namespace df::eval {
namespace {

// C = A * B for d x d row-major matrices.
std::vector<double> matmul(const std::vector<double>& a, const std::vector<double>& b, int d) {
  std::vector<double> c(static_cast<size_t>(d) * d, 0.0);
  for (int i = 0; i < d; ++i) {
    for (int k = 0; k < d; ++k) {
      const double aik = a[static_cast<size_t>(i) * d + k];
      if (aik == 0.0) continue;
      const double* brow = &b[static_cast<size_t>(k) * d];
      double* crow = &c[static_cast<size_t>(i) * d];
      for (int j = 0; j < d; ++j) crow[j] += aik * brow[j];
    }
  }
  return c;
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

double trace(const SymMatrix& m) {
  double t = 0;
  for (int i = 0; i < m.dim; ++i) t += m.at(i, i);
  return t;
}

// Sum of the singular values (nuclear norm) of a d x d row-major matrix by one-sided
// (Hestenes) Jacobi: columns are rotated until pairwise orthogonal; the singular values are
// then the column norms. NaN when it does not converge.
// ref: Hestenes 1958; Demmel & Veselic 1992 (one-sided Jacobi is accurate for small singular
// values, which matters for rank-deficient covariances).
double nuclear_norm(std::vector<double> m, int d, int max_sweeps = 100) {
  // Work on columns: u[c * d + r] = m[r * d + c].
  std::vector<double> u(static_cast<size_t>(d) * d);
  for (int r = 0; r < d; ++r)
    for (int c = 0; c < d; ++c) u[static_cast<size_t>(c) * d + r] = m[static_cast<size_t>(r) * d + c];
  bool converged = false;
  for (int sweep = 0; sweep < max_sweeps && !converged; ++sweep) {
    converged = true;
    for (int p = 0; p < d - 1; ++p) {
      double* up = &u[static_cast<size_t>(p) * d];
      for (int q = p + 1; q < d; ++q) {
        double* uq = &u[static_cast<size_t>(q) * d];
        double alpha = 0, beta = 0, gamma = 0;
        for (int k = 0; k < d; ++k) {
          alpha += up[k] * up[k];
          beta += uq[k] * uq[k];
          gamma += up[k] * uq[k];
        }
        if (alpha == 0 || beta == 0) continue;
        if (std::abs(gamma) <= 1e-15 * std::sqrt(alpha * beta)) continue;
        converged = false;
        const double zeta = (beta - alpha) / (2 * gamma);
        const double t = (zeta >= 0 ? 1.0 : -1.0) / (std::abs(zeta) + std::sqrt(1 + zeta * zeta));
        const double c = 1 / std::sqrt(1 + t * t);
        const double s = c * t;
        for (int k = 0; k < d; ++k) {
          const double a = up[k], b = uq[k];
          up[k] = c * a - s * b;
          uq[k] = s * a + c * b;
        }
      }
    }
  }
  if (!converged) return std::nan("");
  double sum = 0;
  for (int c = 0; c < d; ++c) {
    double n2 = 0;
    for (int k = 0; k < d; ++k) n2 += u[static_cast<size_t>(c) * d + k] * u[static_cast<size_t>(c) * d + k];
    sum += std::sqrt(n2);
  }
  return sum;
}

// Tr((S1 S2)^1/2) = Tr((S1^1/2 S2 S1^1/2)^1/2) (S1 S2 is similar to the symmetric PSD matrix
// S1^1/2 S2 S1^1/2, ../shared/docs/SPECS.md §7) = the sum of the singular values of S2^1/2 S1^1/2, since
// (S2^1/2 S1^1/2)^T (S2^1/2 S1^1/2) = S1^1/2 S2 S1^1/2. The square roots come from the Jacobi
// eigen-decomposition; taking singular values of the product instead of eigenvalues of
// S1^1/2 S2 S1^1/2 avoids squaring, so tiny eigenvalues do not turn rounding noise into
// sqrt(noise). Returns NaN when a decomposition fails to converge or a value is not finite.
double trace_sqrt_product(const SymMatrix& s1, const SymMatrix& s2) {
  const int d = s1.dim;
  if (!all_finite(s1.values) || !all_finite(s2.values)) return std::nan("");
  const SymmetricEigen e1 = symmetric_eigen(s1), e2 = symmetric_eigen(s2);
  if (!e1.converged || !e2.converged) return std::nan("");
  auto root = [d](const SymmetricEigen& e) {
    std::vector<double> r(static_cast<size_t>(d) * d, 0.0);
    for (int k = 0; k < d; ++k) {
      const double s = std::sqrt(std::max(e.eigenvalues[k], 0.0));
      if (s == 0.0) continue;
      for (int i = 0; i < d; ++i) {
        const double vik = e.eigenvectors[static_cast<size_t>(i) * d + k] * s;
        if (vik == 0.0) continue;
        for (int j = 0; j < d; ++j)
          r[static_cast<size_t>(i) * d + j] += vik * e.eigenvectors[static_cast<size_t>(j) * d + k];
      }
    }
    return r;
  };
  const std::vector<double> m = matmul(root(e2), root(e1), d);
  if (!all_finite(m)) return std::nan("");
  return nuclear_norm(m, d);
}

}  // namespace

SymmetricEigen symmetric_eigen(const SymMatrix& input, int max_sweeps) {
  // ref: Golub & Van Loan §8.5.3 (cyclic Jacobi); rotation angle as in Numerical Recipes §11.1
  // (t = sgn(theta) / (|theta| + sqrt(theta^2 + 1)), theta = (a_qq - a_pp) / (2 a_pq)).
  const int n = input.dim;
  std::vector<double> a(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) a[i * n + j] = 0.5 * (input.at(i, j) + input.at(j, i));
  std::vector<double> v(static_cast<size_t>(n) * n, 0.0);
  for (int i = 0; i < n; ++i) v[i * n + i] = 1.0;

  SymmetricEigen out;
  double total = 0;
  for (double x : a) total += x * x;
  if (!std::isfinite(total)) {
    out.eigenvalues.assign(n, std::nan(""));
    out.eigenvectors = v;
    return out;  // converged = false
  }
  const double norm = std::sqrt(total);
  // Converged when the off-diagonal Frobenius norm is <= 1e-13 of the matrix's norm; single
  // entries below 1e-17 of the norm are set to zero (they cannot move any eigenvalue by more
  // than rounding).
  const double tol2 = (1e-13 * norm) * (1e-13 * norm);
  const double negligible = 1e-17 * norm;
  auto off_norm2 = [&] {
    double s = 0;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) s += 2 * a[i * n + j] * a[i * n + j];
    return s;
  };
  out.converged = off_norm2() <= tol2;
  for (int sweep = 0; sweep < max_sweeps && !out.converged; ++sweep) {
    out.sweeps = sweep + 1;
    for (int p = 0; p < n - 1; ++p) {
      for (int q = p + 1; q < n; ++q) {
        const double apq = a[p * n + q];
        if (apq == 0.0) continue;
        const double app = a[p * n + p];
        const double aqq = a[q * n + q];
        // Skip rotations that cannot change the diagonal in double precision.
        if (std::abs(apq) <= negligible) {
          a[p * n + q] = a[q * n + p] = 0.0;
          continue;
        }
        const double theta = (aqq - app) / (2.0 * apq);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        // A' = J^T A J with J the rotation in the (p, q) plane.
        for (int k = 0; k < n; ++k) {
          const double akp = a[k * n + p];
          const double akq = a[k * n + q];
          a[k * n + p] = c * akp - s * akq;
          a[k * n + q] = s * akp + c * akq;
        }
        for (int k = 0; k < n; ++k) {
          const double apk = a[p * n + k];
          const double aqk = a[q * n + k];
          a[p * n + k] = c * apk - s * aqk;
          a[q * n + k] = s * apk + c * aqk;
        }
        a[p * n + q] = a[q * n + p] = 0.0;
        for (int k = 0; k < n; ++k) {
          const double vkp = v[k * n + p];
          const double vkq = v[k * n + q];
          v[k * n + p] = c * vkp - s * vkq;
          v[k * n + q] = s * vkp + c * vkq;
        }
      }
    }
    out.converged = off_norm2() <= tol2;
  }
  // Sort ascending, columns with them.
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return a[x * n + x] < a[y * n + y]; });
  out.eigenvalues.resize(n);
  out.eigenvectors.assign(static_cast<size_t>(n) * n, 0.0);
  for (int k = 0; k < n; ++k) {
    out.eigenvalues[k] = a[order[k] * n + order[k]];
    for (int i = 0; i < n; ++i) out.eigenvectors[i * n + k] = v[i * n + order[k]];
  }
  return out;
}

SymMatrix psd_sqrt(const SymMatrix& m) {
  const int d = m.dim;
  SymmetricEigen e = symmetric_eigen(m);
  SymMatrix r{d, std::vector<double>(static_cast<size_t>(d) * d, 0.0)};
  for (int k = 0; k < d; ++k) {
    const double s = std::sqrt(std::max(e.eigenvalues[k], 0.0));
    for (int i = 0; i < d; ++i)
      for (int j = 0; j < d; ++j)
        r.values[i * d + j] += e.eigenvectors[i * d + k] * s * e.eigenvectors[j * d + k];
  }
  return r;
}

Gaussian fit_gaussian(const std::vector<std::vector<double>>& samples) {
  if (samples.size() < 2) {
    throw input_error("fit_gaussian: need at least 2 samples for a covariance, got ",
                      samples.size());
  }
  const size_t d = samples.front().size();
  if (d == 0) throw input_error("fit_gaussian: samples have dimension 0");
  Gaussian g;
  g.num_samples = static_cast<int>(samples.size());
  g.mean.assign(d, 0.0);
  for (size_t i = 0; i < samples.size(); ++i) {
    if (samples[i].size() != d) {
      throw input_error("fit_gaussian: sample ", i, " has dimension ", samples[i].size(),
                        ", expected ", d);
    }
    for (size_t k = 0; k < d; ++k) {
      if (!std::isfinite(samples[i][k])) {
        throw input_error("fit_gaussian: sample ", i, " has a non-finite value at ", k);
      }
      g.mean[k] += samples[i][k];
    }
  }
  for (double& m : g.mean) m /= static_cast<double>(samples.size());
  // ref: numpy.cov(rowvar=False), ddof = 1.
  g.cov.dim = static_cast<int>(d);
  g.cov.values.assign(d * d, 0.0);
  std::vector<double> c(d);
  for (const auto& s : samples) {
    for (size_t k = 0; k < d; ++k) c[k] = s[k] - g.mean[k];
    for (size_t i = 0; i < d; ++i) {
      const double ci = c[i];
      if (ci == 0.0) continue;
      double* row = &g.cov.values[i * d];
      for (size_t j = i; j < d; ++j) row[j] += ci * c[j];
    }
  }
  const double inv = 1.0 / static_cast<double>(samples.size() - 1);
  for (size_t i = 0; i < d; ++i) {
    for (size_t j = i; j < d; ++j) {
      g.cov.values[i * d + j] *= inv;
      g.cov.values[j * d + i] = g.cov.values[i * d + j];
    }
  }
  return g;
}

void GaussianAccumulator::add(const std::vector<double>& x) {
  if (n_ == 0) {
    if (x.empty()) throw input_error("GaussianAccumulator: a sample of dimension 0");
    shift_ = x;
    sum_.assign(x.size(), 0.0);
    sum_sq_.assign(x.size() * x.size(), 0.0);
  }
  const size_t d = shift_.size();
  if (x.size() != d) {
    throw input_error("GaussianAccumulator: sample ", n_, " has dimension ", x.size(),
                      ", expected ", d);
  }
  std::vector<double> c(d);
  for (size_t k = 0; k < d; ++k) {
    if (!std::isfinite(x[k])) throw input_error("GaussianAccumulator: sample ", n_, " is not finite");
    c[k] = x[k] - shift_[k];
    sum_[k] += c[k];
  }
  for (size_t i = 0; i < d; ++i) {
    const double ci = c[i];
    if (ci == 0.0) continue;
    double* row = &sum_sq_[i * d];
    for (size_t j = i; j < d; ++j) row[j] += ci * c[j];
  }
  ++n_;
}

Gaussian GaussianAccumulator::gaussian() const {
  if (n_ < 2) throw input_error("need at least 2 samples for a covariance, got ", n_);
  const size_t d = shift_.size();
  const double n = static_cast<double>(n_);
  Gaussian g;
  g.num_samples = static_cast<int>(std::min<long long>(n_, 2147483647));
  g.mean.resize(d);
  for (size_t k = 0; k < d; ++k) g.mean[k] = shift_[k] + sum_[k] / n;
  g.cov.dim = static_cast<int>(d);
  g.cov.values.assign(d * d, 0.0);
  // ref: cov = (sum (x-c)(x-c)^T - n m m^T) / (n - 1), m = mean(x - c) (ddof 1, as np.cov).
  for (size_t i = 0; i < d; ++i) {
    for (size_t j = i; j < d; ++j) {
      const double v = (sum_sq_[i * d + j] - sum_[i] * sum_[j] / n) / (n - 1);
      g.cov.values[i * d + j] = g.cov.values[j * d + i] = v;
    }
  }
  return g;
}

void FrechetOptions::validate() const {
  if (!(eps > 0 && std::isfinite(eps))) throw usage_error("Frechet options: eps ", eps, " must be finite and > 0");
}

FrechetResult frechet_distance_detailed(const Gaussian& a, const Gaussian& b,
                                        const FrechetOptions& options) {
  options.validate();
  const int d = static_cast<int>(a.mean.size());
  if (d == 0 || static_cast<int>(b.mean.size()) != d || a.cov.dim != d || b.cov.dim != d ||
      a.cov.values.size() != static_cast<size_t>(d) * d ||
      b.cov.values.size() != static_cast<size_t>(d) * d) {
    throw input_error("frechet_distance: mismatched dimensions (", a.mean.size(), " vs ",
                      b.mean.size(), ")");
  }
  FrechetResult r;
  // ref: ||mu1 - mu2||^2 + Tr(S1) + Tr(S2) - 2 Tr((S1 S2)^1/2) (../shared/docs/SPECS.md §7).
  for (int k = 0; k < d; ++k) r.mean_term += (a.mean[k] - b.mean[k]) * (a.mean[k] - b.mean[k]);
  double tr = trace_sqrt_product(a.cov, b.cov);
  double tr_a = trace(a.cov), tr_b = trace(b.cov);
  if (!std::isfinite(tr)) {
    // ref: pytorch-fid / mint: offset = eps * I added to both covariances.
    SymMatrix ca = a.cov, cb = b.cov;
    for (int i = 0; i < d; ++i) {
      ca.at(i, i) += options.eps;
      cb.at(i, i) += options.eps;
    }
    tr = trace_sqrt_product(ca, cb);
    tr_a = trace(ca);
    tr_b = trace(cb);
    r.used_eps = true;
  }
  r.trace_sqrt = tr;
  r.distance = r.mean_term + tr_a + tr_b - 2.0 * tr;
  if (!std::isfinite(r.distance)) {
    throw internal_error("frechet_distance: not finite even with eps = ", options.eps);
  }
  // The distance is >= 0; rounding can leave about -1e-12 of the traces for equal inputs.
  r.distance = std::max(r.distance, 0.0);
  return r;
}

double frechet_distance(const Gaussian& a, const Gaussian& b, const FrechetOptions& options) {
  return frechet_distance_detailed(a, b, options).distance;
}

double frechet_distance(const std::vector<std::vector<double>>& a,
                        const std::vector<std::vector<double>>& b, const FrechetOptions& options) {
  options.validate();
  return frechet_distance(fit_gaussian(a), fit_gaussian(b), options);
}

}  // namespace df::eval

// Frechet distance between Gaussians fitted to feature sets (FID-style), Torch-free and
// dependency-free (../shared/docs/METRICS.md §4, ../shared/docs/SPECS.md §7).
//
//   df::eval::Gaussian g = df::eval::fit_gaussian(generated_features);   // N x d
//   df::eval::Gaussian r = df::eval::fit_gaussian(reference_features);
//   double fd = df::eval::frechet_distance(g, r);
//
// Numerics: Tr((S1 S2)^1/2) is computed as the sum of sqrt(max(lambda, 0)) over the eigenvalues
// of the symmetric PSD matrix S1^1/2 S2 S1^1/2 (similar to S1 S2), with S1^1/2 from a cyclic
// Jacobi eigen-decomposition (double precision). This is exact for rank-deficient covariances
// (fewer samples than dimensions), where scipy.linalg.sqrtm is not.
// Thread safety: all functions are pure.
#pragma once

#include <cstddef>
#include <vector>

namespace df::eval {

// A d x d symmetric matrix, row-major (m[r * d + c]).
struct SymMatrix {
  int dim = 0;
  std::vector<double> values;
  double& at(int r, int c) { return values[static_cast<std::size_t>(r) * dim + c]; }
  double at(int r, int c) const { return values[static_cast<std::size_t>(r) * dim + c]; }
};

struct Gaussian {
  std::vector<double> mean;  // d
  SymMatrix cov;             // d x d, sample covariance with ddof = 1 (np.cov(rowvar=False))
  int num_samples = 0;
};

struct SymmetricEigen {
  std::vector<double> eigenvalues;   // ascending
  std::vector<double> eigenvectors;  // d x d row-major, column k = eigenvector of eigenvalue k
  int sweeps = 0;                    // Jacobi sweeps used
  bool converged = false;
};

// Cyclic Jacobi eigen-decomposition of a symmetric matrix (only the matrix's symmetric part is
// used). Converges when the off-diagonal Frobenius norm falls below 1e-13 of the total norm,
// or stops after max_sweeps (converged = false).
// ref: Golub & Van Loan, Matrix Computations (4th ed.) §8.5.3, cyclic Jacobi; Rutishauser's
// rotation formulas (Numerical Recipes §11.1).
SymmetricEigen symmetric_eigen(const SymMatrix& a, int max_sweeps = 100);

// The PSD square root V diag(sqrt(max(lambda, 0))) V^T.
SymMatrix psd_sqrt(const SymMatrix& a);

// Mean and sample covariance (ddof = 1) of N samples of dimension d (N >= 2, every sample the
// same non-zero size, all values finite). Throws df::Error (kInput) otherwise.
Gaussian fit_gaussian(const std::vector<std::vector<double>>& samples);

// Streaming mean and covariance (ddof = 1) for large sample sets (every frame of many clips):
// sums of (x - c) and (x - c)(x - c)^T about the first sample c, so memory is O(d^2).
class GaussianAccumulator {
 public:
  // Throws input_error for a dimension change or a non-finite value.
  void add(const std::vector<double>& x);
  long long count() const { return n_; }
  // Throws input_error for fewer than 2 samples.
  Gaussian gaussian() const;

 private:
  long long n_ = 0;
  std::vector<double> shift_, sum_, sum_sq_;  // sum_sq_ is d x d (upper triangle used)
};

struct FrechetOptions {
  // Added to both covariance diagonals when the first result is not finite (pytorch-fid / mint
  // use 1e-6, Bailando 1e-5).
  double eps = 1e-6;

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

struct FrechetResult {
  double distance = 0;        // ||mu1 - mu2||^2 + Tr(S1) + Tr(S2) - 2 Tr((S1 S2)^1/2), clamped at 0
                              // (rounding can give -1e-12 for equal inputs)
  double mean_term = 0;       // ||mu1 - mu2||^2
  double trace_sqrt = 0;      // Tr((S1 S2)^1/2)
  bool used_eps = false;      // the eps fallback was needed
};

// ref: Dowson & Landau 1982 (Frechet distance of multivariate normals); pytorch-fid
// calculate_frechet_distance as vendored in google-research/mint tools/calculate_fid_scores.py;
// ../shared/docs/SPECS.md §7 (stable symmetric formulation). Throws df::Error (kInput) on mismatched
// dimensions and (kInternal) when even the eps fallback gives a non-finite value.
FrechetResult frechet_distance_detailed(const Gaussian& a, const Gaussian& b,
                                        const FrechetOptions& options = {});
double frechet_distance(const Gaussian& a, const Gaussian& b, const FrechetOptions& options = {});
// Fits both Gaussians, then the distance.
double frechet_distance(const std::vector<std::vector<double>>& a,
                        const std::vector<std::vector<double>>& b,
                        const FrechetOptions& options = {});

}  // namespace df::eval

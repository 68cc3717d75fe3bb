// Frechet distance: hand-worked cases, the Jacobi eigen-decomposition, and parity with a direct
// numpy + scipy.linalg.sqrtm computation (tests/fixtures/frechet_ref.py).
#include "eval/frechet.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "test_util.h"

namespace df::eval {
namespace {

using Samples = std::vector<std::vector<double>>;

Samples random_samples(int n, int d, unsigned seed, double scale = 1.0, double shift = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  // Correlated features: x = L z with a random lower-triangular L.
  std::vector<double> l(static_cast<size_t>(d) * d, 0.0);
  for (int i = 0; i < d; ++i)
    for (int j = 0; j <= i; ++j) l[i * d + j] = nd(rng) * (i == j ? 1.0 : 0.3);
  Samples s(n, std::vector<double>(d));
  for (int k = 0; k < n; ++k) {
    std::vector<double> z(d);
    for (auto& v : z) v = nd(rng);
    for (int i = 0; i < d; ++i) {
      double x = 0;
      for (int j = 0; j <= i; ++j) x += l[i * d + j] * z[j];
      s[k][i] = scale * x + shift;
    }
  }
  return s;
}

SymMatrix random_symmetric(int d, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  SymMatrix m{d, std::vector<double>(static_cast<size_t>(d) * d)};
  for (int i = 0; i < d; ++i)
    for (int j = i; j < d; ++j) m.at(i, j) = m.at(j, i) = u(rng);
  return m;
}

TEST(frechet_test, jacobi_eigenvalues_of_a_2x2_by_hand) {
  // [[2, 1], [1, 2]] has eigenvalues 1 and 3 with eigenvectors (1, -1)/sqrt2 and (1, 1)/sqrt2.
  SymMatrix m{2, {2, 1, 1, 2}};
  SymmetricEigen e = symmetric_eigen(m);
  ASSERT_TRUE(e.converged);
  EXPECT_NEAR(e.eigenvalues[0], 1.0, 1e-14);
  EXPECT_NEAR(e.eigenvalues[1], 3.0, 1e-14);
  EXPECT_NEAR(std::abs(e.eigenvectors[0 * 2 + 1]), 1 / std::sqrt(2.0), 1e-14);
  EXPECT_NEAR(e.eigenvectors[0 * 2 + 1], e.eigenvectors[1 * 2 + 1], 1e-14);  // (1, 1) for 3
  EXPECT_NEAR(e.eigenvectors[0 * 2 + 0], -e.eigenvectors[1 * 2 + 0], 1e-14);  // (1, -1) for 1
}

TEST(frechet_test, jacobi_reconstructs_a_72x72_matrix) {
  const int d = 72;
  SymMatrix m = random_symmetric(d, 7);
  SymmetricEigen e = symmetric_eigen(m);
  ASSERT_TRUE(e.converged);
  EXPECT_LT(e.sweeps, 20);
  double max_err = 0, max_orth = 0;
  for (int i = 0; i < d; ++i) {
    for (int j = 0; j < d; ++j) {
      double a = 0, o = 0;
      for (int k = 0; k < d; ++k) {
        a += e.eigenvectors[i * d + k] * e.eigenvalues[k] * e.eigenvectors[j * d + k];
        o += e.eigenvectors[k * d + i] * e.eigenvectors[k * d + j];
      }
      max_err = std::max(max_err, std::abs(a - m.at(i, j)));
      max_orth = std::max(max_orth, std::abs(o - (i == j ? 1.0 : 0.0)));
    }
  }
  EXPECT_LT(max_err, 1e-12);
  EXPECT_LT(max_orth, 1e-12);
  for (int k = 1; k < d; ++k) EXPECT_LE(e.eigenvalues[k - 1], e.eigenvalues[k]);
}

TEST(frechet_test, psd_sqrt_squares_back) {
  Samples s = random_samples(100, 10, 3);
  Gaussian g = fit_gaussian(s);
  SymMatrix r = psd_sqrt(g.cov);
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 10; ++j) {
      double a = 0;
      for (int k = 0; k < 10; ++k) a += r.at(i, k) * r.at(k, j);
      EXPECT_NEAR(a, g.cov.at(i, j), 1e-12);
    }
  }
}

TEST(frechet_test, fit_gaussian_by_hand) {
  // (0,0), (2,0), (0,2), (2,2): mean (1,1); ddof-1 covariance 4/3 I.
  Gaussian g = fit_gaussian({{0, 0}, {2, 0}, {0, 2}, {2, 2}});
  EXPECT_EQ(g.num_samples, 4);
  EXPECT_DOUBLE_EQ(g.mean[0], 1.0);
  EXPECT_DOUBLE_EQ(g.mean[1], 1.0);
  EXPECT_NEAR(g.cov.at(0, 0), 4.0 / 3.0, 1e-15);
  EXPECT_NEAR(g.cov.at(1, 1), 4.0 / 3.0, 1e-15);
  EXPECT_NEAR(g.cov.at(0, 1), 0.0, 1e-15);
}

TEST(frechet_test, streaming_accumulator_matches_fit_gaussian) {
  Samples s = random_samples(500, 12, 21, 2.0, 100.0);  // a large offset tests the shift
  GaussianAccumulator acc;
  for (const auto& x : s) acc.add(x);
  EXPECT_EQ(acc.count(), 500);
  Gaussian a = acc.gaussian(), b = fit_gaussian(s);
  for (int k = 0; k < 12; ++k) EXPECT_NEAR(a.mean[k], b.mean[k], 1e-10);
  for (size_t k = 0; k < a.cov.values.size(); ++k) EXPECT_NEAR(a.cov.values[k], b.cov.values[k], 1e-9);
  GaussianAccumulator one;
  one.add({1.0, 2.0});
  EXPECT_THROW(one.gaussian(), df::Error);
  EXPECT_THROW(one.add({1.0}), df::Error);
}

TEST(frechet_test, identical_sets_give_zero) {
  Samples s = random_samples(300, 20, 11);
  EXPECT_NEAR(frechet_distance(s, s), 0.0, 1e-9);
  // Not only thanks to the clamp at 0: Tr((S S)^1/2) = Tr(S) to rounding.
  Gaussian g = fit_gaussian(s);
  double tr = 0;
  for (int i = 0; i < 20; ++i) tr += g.cov.at(i, i);
  EXPECT_NEAR(frechet_distance_detailed(g, g).trace_sqrt, tr, 1e-12 * tr);
}

TEST(frechet_test, a_known_shift_gives_its_squared_norm) {
  // Same covariance, means apart by c: FD = |c|^2 exactly.
  Samples a = random_samples(200, 8, 5);
  Samples b = a;
  std::vector<double> c = {0.5, -1, 2, 0, 0.25, 0, 0, 3};
  double c2 = 0;
  for (double x : c) c2 += x * x;
  for (auto& r : b)
    for (int k = 0; k < 8; ++k) r[k] += c[k];
  EXPECT_NEAR(frechet_distance(a, b), c2, 1e-9);
}

TEST(frechet_test, diagonal_gaussians_by_hand) {
  // Commuting covariances: FD = |mu1 - mu2|^2 + sum_i (sqrt(a_i) - sqrt(b_i))^2.
  Gaussian a{{0, 0, 0}, {3, {1, 0, 0, 0, 4, 0, 0, 0, 9}}, 10};
  Gaussian b{{1, 0, 2}, {3, {4, 0, 0, 0, 4, 0, 0, 0, 1}}, 10};
  // |(1,0,2)|^2 = 5; (1-2)^2 + 0 + (3-1)^2 = 5.
  EXPECT_NEAR(frechet_distance(a, b), 10.0, 1e-12);
  // 1-d: (mu1 - mu2)^2 + (sigma1 - sigma2)^2.
  Gaussian c{{2}, {1, {0.25}}, 5}, d{{-1}, {1, {4.0}}, 5};
  EXPECT_NEAR(frechet_distance(c, d), 9.0 + 1.5 * 1.5, 1e-12);
}

TEST(frechet_test, rank_deficient_covariances_are_exact) {
  // Two 3-d Gaussians living in the x-y plane (zero variance in z): FD equals the 2-d one.
  Gaussian a{{0, 0, 0}, {3, {1, 0, 0, 0, 4, 0, 0, 0, 0}}, 10};
  Gaussian b{{0, 0, 0}, {3, {4, 0, 0, 0, 1, 0, 0, 0, 0}}, 10};
  FrechetResult r = frechet_distance_detailed(a, b);
  EXPECT_FALSE(r.used_eps);
  EXPECT_NEAR(r.distance, 2.0, 1e-12);  // (1-2)^2 + (2-1)^2
}

TEST(frechet_test, bad_input_is_an_input_error) {
  EXPECT_THROW(fit_gaussian({{1, 2}}), df::Error);
  EXPECT_THROW(fit_gaussian({{1, 2}, {1}}), df::Error);
  EXPECT_THROW(fit_gaussian({{1, NAN}, {1, 2}}), df::Error);
  Gaussian a = fit_gaussian({{0, 0}, {1, 1}}), b = fit_gaussian({{0}, {1}});
  try {
    frechet_distance(a, b);
    FAIL() << "mismatched dimensions accepted";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
  }
}

// ---- Parity with numpy + scipy.linalg.sqrtm ----

bool have_python_scipy() {
  if (!std::filesystem::exists("/usr/bin/python3")) return false;
  auto r = df::test::run_program({"/usr/bin/python3", "-c", "import numpy, scipy.linalg"});
  return r.exit_code == 0;
}

void write_samples(const std::filesystem::path& p, const Samples& s) {
  std::ofstream f(p);
  char buf[40];
  for (const auto& r : s) {
    for (size_t k = 0; k < r.size(); ++k) {
      std::snprintf(buf, sizeof buf, "%.17g", r[k]);
      f << (k ? " " : "") << buf;
    }
    f << "\n";
  }
}

struct PyResult {
  double fd = 0, trace = 0;
  int used_eps = 0;
};

// tests/fixtures/frechet_ref.py under the checkout (DANCEFORMER_SOURCE_DIR), else searched
// upwards from the working directory (ctest runs in <build>/tests).
std::filesystem::path reference_script() {
  const std::filesystem::path rel = "tests/fixtures/frechet_ref.py";
  if (std::filesystem::exists(df::test::source_dir() / rel)) return df::test::source_dir() / rel;
  for (auto d = std::filesystem::current_path(); !d.empty(); d = d.parent_path()) {
    if (std::filesystem::exists(d / rel)) return d / rel;
    if (d == d.parent_path()) break;
  }
  return df::test::source_dir() / rel;
}

PyResult python_frechet(const Samples& a, const Samples& b) {
  df::test::TempDir dir;
  write_samples(dir / "a.txt", a);
  write_samples(dir / "b.txt", b);
  const auto script = reference_script();
  EXPECT_TRUE(std::filesystem::exists(script)) << script;
  auto r = df::test::run_program(
      {"/usr/bin/python3", script.string(), (dir / "a.txt").string(), (dir / "b.txt").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  PyResult out;
  std::istringstream is(r.out);
  is >> out.fd >> out.trace >> out.used_eps;
  EXPECT_FALSE(is.fail()) << "cannot parse: " << r.out;
  return out;
}

TEST(frechet_test, matches_scipy_sqrtm_on_full_rank_data) {
  if (!have_python_scipy()) GTEST_SKIP() << "/usr/bin/python3 lacks numpy or scipy";
  struct Case {
    int n_a, n_b, d;
    double scale_b, shift_b;
  };
  for (const Case& c : {Case{200, 150, 5, 1.0, 0.0}, Case{500, 400, 20, 1.5, 0.3},
                        Case{600, 500, 72, 0.7, -0.2}}) {
    Samples a = random_samples(c.n_a, c.d, 100 + c.d);
    Samples b = random_samples(c.n_b, c.d, 200 + c.d, c.scale_b, c.shift_b);
    const PyResult py = python_frechet(a, b);
    const FrechetResult ours = frechet_distance_detailed(fit_gaussian(a), fit_gaussian(b));
    EXPECT_NEAR(ours.distance, py.fd, 1e-8 * std::max(1.0, std::abs(py.fd))) << "d = " << c.d;
    EXPECT_NEAR(ours.trace_sqrt, py.trace, 1e-8 * std::max(1.0, py.trace)) << "d = " << c.d;
  }
}

TEST(frechet_test, matches_scipy_sqrtm_on_rank_deficient_data) {
  // 40 samples of 72-d features (the AIST++ protocol's case): both covariances have rank <= 39.
  if (!have_python_scipy()) GTEST_SKIP() << "/usr/bin/python3 lacks numpy or scipy";
  Samples a = random_samples(40, 72, 31);
  Samples b = random_samples(40, 72, 32, 1.2, 0.1);
  const PyResult py = python_frechet(a, b);
  const FrechetResult ours = frechet_distance_detailed(fit_gaussian(a), fit_gaussian(b));
  // sqrtm of a singular product is less accurate than the symmetric route; 1e-6 relative.
  EXPECT_NEAR(ours.distance, py.fd, 1e-6 * std::abs(py.fd));
  EXPECT_FALSE(ours.used_eps);
}

}  // namespace
}  // namespace df::eval

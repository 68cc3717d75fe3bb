// The installed package as its users meet it: `cmake --install` into a temporary
// prefix (the CTest fixture install.prefix, tests/CMakeLists.txt), then
//   - the layout: binary, library, header, model, CMake package, pkg-config file;
//   - a separate CMake project (tests/consumer) configured with find_package(danceformer),
//     built, run: its .glb and its joint positions equal the installed `danceformer generate
//     --seed 1` within 1 mm;
//   - the same program built with `pkg-config --cflags --libs danceformer` only;
//   - the library exports only the danceformer:: API.
// DANCEFORMER_TEST_PREFIX names the prefix; the test skips when it is unset (run by hand).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/motion_io.h"
#include "motion/clip.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace fs = std::filesystem;
using df::test::run_program;
using df::test::TempDir;

namespace {

fs::path prefix() {
  const char* p = std::getenv("DANCEFORMER_TEST_PREFIX");
  return p && *p ? fs::path(p) : fs::path();
}

#define REQUIRE_PREFIX()                                                                              \
  do {                                                                                                \
    if (prefix().empty()) GTEST_SKIP() << "DANCEFORMER_TEST_PREFIX is unset (ctest installs into one)"; \
  } while (0)

fs::path example_song() { return df::test::source_dir() / "samples" / "sectoid_metal_madness_excerpt.ogg"; }

// Runs a program with DANCEFORMER_MODEL unset: the installed files must find the model themselves.
df::test::CliResult run_clean(std::vector<std::string> argv, const fs::path& cwd = {}) {
  argv.insert(argv.begin(), {"env", "-u", "DANCEFORMER_MODEL"});
  return run_program(argv, cwd);
}

std::vector<df::motion::PerJoint<df::motion::Vec3>> joints_of(const fs::path& motion_file) {
  return df::motion::joint_positions(df::motion::smpl_skeleton(), df::io::read_motion(motion_file));
}

// The consumer's text: one line per frame, 24 x (x y z).
std::vector<df::motion::PerJoint<df::motion::Vec3>> read_joints_text(const fs::path& p) {
  std::ifstream f(p);
  std::vector<df::motion::PerJoint<df::motion::Vec3>> out;
  std::string line;
  while (std::getline(f, line)) {
    std::istringstream is(line);
    df::motion::PerJoint<df::motion::Vec3> fr;
    for (auto& v : fr) is >> v.x >> v.y >> v.z;
    if (is) out.push_back(fr);
  }
  return out;
}

double max_distance(const std::vector<df::motion::PerJoint<df::motion::Vec3>>& a,
                    const std::vector<df::motion::PerJoint<df::motion::Vec3>>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t f = 0; f < std::min(a.size(), b.size()); ++f)
    for (int j = 0; j < df::motion::kNumJoints; ++j) m = std::max(m, df::motion::norm(a[f][j] - b[f][j]));
  return m;
}

// The installed CLI's dance of the example song, seed 1 (made once).
const fs::path& cli_glb() {
  static TempDir* dir = new TempDir;
  static const fs::path glb = [] {
    const fs::path out = *dir / "cli.glb";
    const auto r = run_clean({(prefix() / "bin" / "danceformer").string(), "generate", example_song().string(), "--seed",
                              "1", "-o", out.string()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return out;
  }();
  return glb;
}

// Runs a consumer binary on the example song and checks its dance against the CLI's.
void check_consumer(const fs::path& exe, const fs::path& dir) {
  const auto r = run_clean({exe.string(), example_song().string(), (dir / "api.glb").string(), (dir / "joints.txt").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  // It found the installed model by itself, beside the installed library.
  EXPECT_NE(r.out.find((prefix() / "share" / "danceformer" / "danceformer-default.dfm").lexically_normal().string()),
            std::string::npos)
      << r.out;
  const auto cli = joints_of(cli_glb());
  ASSERT_GT(cli.size(), 1000u);
  EXPECT_LT(max_distance(read_joints_text(dir / "joints.txt"), cli), 1e-3);
  EXPECT_LT(max_distance(joints_of(dir / "api.glb"), cli), 1e-3);
}

}  // namespace

TEST(Install, TheLayoutIsComplete) {
  REQUIRE_PREFIX();
  const fs::path p = prefix();
  for (const char* f : {"bin/danceformer", "include/danceformer/danceformer.h", "share/danceformer/danceformer-default.dfm",
                        "share/danceformer/danceformer-default.md", "share/danceformer/sectoid_metal_madness_excerpt.ogg",
                        "share/danceformer/COPYRIGHT.sectoid", "lib/cmake/danceformer/danceformerConfig.cmake",
                        "lib/cmake/danceformer/danceformerConfigVersion.cmake", "lib/cmake/danceformer/danceformerTargets.cmake",
                        "lib/pkgconfig/danceformer.pc", "lib/libdanceformer.so"})
    EXPECT_TRUE(fs::exists(p / f)) << f;
  // The installed binary runs and finds the installed model and example song (no SONG given).
  TempDir d;
  const auto r = run_clean({(p / "bin" / "danceformer").string(), "generate", "-o", (d / "x.bvh").string()}, d.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("share/danceformer/danceformer-default.dfm"), std::string::npos) << r.err;
}

TEST(Install, ACMakeProjectFindsThePackageAndMakesTheSameDance) {
  REQUIRE_PREFIX();
  TempDir d;
  const fs::path build = d / "build";
  auto c = run_program({"cmake", "-S", (df::test::source_dir() / "tests" / "consumer").string(), "-B", build.string(),
                        "-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_PREFIX_PATH=" + prefix().string(),
                        std::string("-DCMAKE_CXX_FLAGS=") + DF_TEST_CONSUMER_FLAGS},
                       {}, 300);
  ASSERT_EQ(c.exit_code, 0) << c.out << c.err;
  c = run_program({"cmake", "--build", build.string(), "--verbose"}, {}, 300);
  ASSERT_EQ(c.exit_code, 0) << c.out << c.err;
  check_consumer(build / "consumer", d.path());
}

TEST(Install, PkgConfigBuildsTheSameProgram) {
  REQUIRE_PREFIX();
  if (!df::test::have_program("pkg-config")) GTEST_SKIP() << "needs pkg-config";
  TempDir d;
  const fs::path pc = prefix() / "lib" / "pkgconfig";
  const std::string cmd = std::string("c++ -O1 ") + DF_TEST_CONSUMER_FLAGS + " -o '" + (d / "consumer").string() + "' '" +
                          (df::test::source_dir() / "tests" / "consumer" / "main.cpp").string() +
                          "' $(PKG_CONFIG_PATH='" + pc.string() + "' pkg-config --cflags --libs danceformer)";
  const auto c = run_program({"sh", "-c", cmd});
  ASSERT_EQ(c.exit_code, 0) << cmd << "\n" << c.out << c.err;
  check_consumer(d / "consumer", d.path());
}

TEST(Install, TheLibraryExportsOnlyTheApi) {
  REQUIRE_PREFIX();
  if (!df::test::have_program("nm")) GTEST_SKIP() << "needs nm";
  const auto r = run_program({"nm", "-D", "-C", "--defined-only", (prefix() / "lib" / "libdanceformer.so").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream is(r.out);
  std::string line;
  int api = 0;
  for (; std::getline(is, line);) {
    api += line.find("danceformer::") != std::string::npos;
    EXPECT_EQ(line.find("df::"), std::string::npos) << line;
  }
  EXPECT_GT(api, 10);
}

// Corrupted inputs: every reader either reads the file or throws df::Error (input), never
// crashes, hangs or throws anything else. Random byte mutations and truncations of good files.
#include <gtest/gtest.h>

#include <random>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"

using namespace df;

namespace {

template <typename Parse>
void mutate_and_parse(const std::string& good, Parse parse, unsigned seed, int rounds) {
  std::mt19937 rng(seed);
  int accepted = 0, rejected = 0;
  for (int i = 0; i < rounds; ++i) {
    std::string s = good;
    const int kind = i % 3;
    if (kind == 0) {
      s.resize(std::uniform_int_distribution<size_t>(0, s.size())(rng));
    } else {
      const int n = 1 + static_cast<int>(rng() % 8);
      for (int k = 0; k < n; ++k) {
        s[std::uniform_int_distribution<size_t>(0, s.size() - 1)(rng)] = static_cast<char>(rng() & 0xff);
      }
    }
    try {
      parse(s);
      ++accepted;
    } catch (const df::Error& e) {
      EXPECT_EQ(e.kind(), df::ErrorKind::kInput) << e.what();
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);
  std::printf("accepted %d, rejected %d of %d corrupted files\n", accepted, rejected, rounds);
}

}  // namespace

TEST(robustness_test, corrupted_json_and_bvh) {
  const auto clip = test::random_clip(4, 30, 9);
  mutate_and_parse(io::json_motion_text(clip), [](const std::string& s) { io::parse_json_motion(s, "x.json"); }, 1, 600);
  mutate_and_parse(io::bvh_text(clip), [](const std::string& s) { io::parse_bvh(s, "x.bvh"); }, 2, 600);
}

TEST(robustness_test, corrupted_pickles) {
  if (!std::filesystem::exists("/usr/bin/python3") ||
      test::run_program({"/usr/bin/python3", "-c", "import numpy"}).exit_code != 0) {
    GTEST_SKIP() << "needs /usr/bin/python3 with numpy (python3-numpy)";
  }
  test::TempDir dir;
  for (const char* protocol : {"2", "4", "5"}) {
    const auto r = test::run_program({"/usr/bin/python3",
        (test::source_dir() / "tests/fixtures/make_aist_fixture.py").string(), dir.path().string(), protocol});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto b = read_file_bytes(dir / "motion.pkl");
    mutate_and_parse(std::string(b.begin(), b.end()), [](const std::string& s) {
      io::parse_aist(std::span(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), "x.pkl");
    }, 3, 1500);
  }
}

TEST(robustness_test, corrupted_glb) {
  test::TempDir dir;
  io::write_motion(dir / "good.glb", test::random_clip(4, 30, 9));
  const auto b = read_file_bytes(dir / "good.glb");
  mutate_and_parse(std::string(b.begin(), b.end()), [&](const std::string& s) {
    write_file_atomic(dir / "bad.glb", s);
    io::read_motion(dir / "bad.glb");
  }, 4, 400);
}

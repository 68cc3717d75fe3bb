// The user's binary starts without LibTorch (convert of 3 minutes well under a second;
// generate a 30 s song in under a second, process start included): build/bin/danceformer
// must not link LibTorch, and the LibTorch commands must reach danceformer-torch through it.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "test_util.h"

namespace {

std::string command_output(const std::string& cmd) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> p(::popen(cmd.c_str(), "r"), ::pclose);
  if (!p) return out;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p.get())) > 0) out.append(buf.data(), n);
  return out;
}

// Nor FFmpeg: its libraries (and their ~120 dependencies: 48 ms of every process start) are
// loaded only when a file needs them (ffmpeg_is_loaded_only_for_files_that_need_it).
TEST(startup_test, danceformer_links_neither_libtorch_nor_ffmpeg) {
  const char* bin = std::getenv("DANCEFORMER_BIN");
  ASSERT_NE(bin, nullptr);
  if (!df::test::have_program("ldd")) GTEST_SKIP() << "needs ldd";
  const std::string libs = command_output("ldd '" + std::string(bin) + "' 2>&1");
  ASSERT_NE(libs.find("libc.so"), std::string::npos) << "ldd gave no library list:\n" << libs;
  EXPECT_EQ(libs.find("libtorch"), std::string::npos) << bin << " links LibTorch:\n" << libs;
  EXPECT_EQ(libs.find("libc10"), std::string::npos) << bin << " links LibTorch's c10:\n" << libs;
  EXPECT_EQ(libs.find("libavcodec"), std::string::npos) << bin << " links FFmpeg:\n" << libs;
  EXPECT_EQ(libs.find("libavformat"), std::string::npos) << bin << " links FFmpeg:\n" << libs;
}

// FFmpeg's libraries are loaded when a file needs them: not for a WAV, loaded for an M4A, which
// then decodes.
TEST(startup_test, ffmpeg_is_loaded_only_for_files_that_need_it) {
  const char* bin = std::getenv("DANCEFORMER_BIN");
  ASSERT_NE(bin, nullptr);
  if (!df::test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg to make the M4A";
  df::test::TempDir d;
  const std::string wav = (d / "a.wav").string(), m4a = (d / "a.m4a").string();
  ASSERT_EQ(std::system(("ffmpeg -loglevel error -y -f lavfi -i sine=frequency=440:duration=3 '" + wav + "' && "
                         "ffmpeg -loglevel error -y -i '" + wav + "' -c:a aac '" + m4a + "'")
                            .c_str()),
            0);
  // LD_DEBUG=libs makes the dynamic loader name every library it loads, dlopen included.
  auto loaded = [&](const std::string& song) {
    return command_output("LD_DEBUG=libs '" + std::string(bin) + "' beats '" + song + "' -o '" + song + ".txt' 2>&1");
  };
  const std::string for_wav = loaded(wav), for_m4a = loaded(m4a);
  ASSERT_NE(for_wav.find("libsndfile"), std::string::npos) << "LD_DEBUG gave no list:\n" << for_wav.substr(0, 2000);
  EXPECT_EQ(for_wav.find("libavcodec"), std::string::npos) << "a WAV loaded FFmpeg";
  EXPECT_NE(for_m4a.find("libavformat"), std::string::npos) << "an M4A did not load FFmpeg";
  EXPECT_NE(for_m4a.find("BPM"), std::string::npos) << for_m4a.substr(for_m4a.size() > 3000 ? for_m4a.size() - 3000 : 0);
}

TEST(startup_test, torch_commands_are_forwarded_or_refused_clearly) {
  const char* bin = std::getenv("DANCEFORMER_BIN");
  ASSERT_NE(bin, nullptr);
  const auto torch_bin = std::filesystem::path(bin).parent_path() / "danceformer-torch";
  const auto r = df::test::run_cli({"train", "--help"});
  if (std::filesystem::exists(torch_bin)) {
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find("--data"), std::string::npos) << "train's own help, from danceformer-torch:\n" << r.out;
  } else {
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("needs LibTorch"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("danceformer-torch"), std::string::npos) << r.err;
  }
  // --help of danceformer lists them either way.
  const auto h = df::test::run_cli({"--help"});
  EXPECT_NE(h.out.find("train"), std::string::npos) << h.out;
  EXPECT_NE(h.out.find("bench"), std::string::npos) << h.out;
}

}  // namespace

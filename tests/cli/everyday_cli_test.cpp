// Robust in everyday use, through the CLI as a user runs it: a kill during
// --preview leaves no folder and no process, a missing ffmpeg is refused before any work, the
// command line suggests what was meant, --help has one style of defaults, and convert keeps
// generate's curves and frame rate. The audio rows (M4A, Opus, cut-short files, a text file
// named .mp3, 8 kHz) are in the bad-input table (bad_input_test.cpp).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>
#include <utility>

#include "../audio/wav_writer.h"
#include "io/motion_io.h"
#include "test_util.h"

extern char** environ;

namespace fs = std::filesystem;
using df::test::run_cli;
using df::test::TempDir;

namespace {

const fs::path kModel = df::test::source_dir() / "models" / "danceformer-default.dfm";

std::string bin() {
  const char* b = std::getenv("DANCEFORMER_BIN");
  return b ? b : "danceformer";
}

void click_song(const fs::path& p, double seconds) {
  df::test::write_wav16(p, df::test::click_track(seconds, 22050, df::test::grid(0.5, 0.5, seconds - 0.5), 0.05), 22050,
                        1);
}

// The pids of the processes whose command line mentions `text` (and that are not `self`).
std::vector<int> processes_mentioning(const std::string& text, int self) {
  std::vector<int> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    const int pid = std::stoi(name);
    if (pid == self) continue;
    // A process may end while it is read (ESRCH from the read, thrown by the stream): it no
    // longer runs, so it mentions nothing.
    std::string cmd;
    try {
      std::ifstream in(e.path() / "cmdline", std::ios::binary);
      cmd.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    } catch (const std::exception&) {
      continue;
    }
    if (cmd.find(text) != std::string::npos) out.push_back(pid);
  }
  return out;
}

// Starts generate --preview, waits until ffmpeg runs, sends `sig`, and checks what is left.
void kill_during_preview(int sig) {
  if (!df::test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg";
  TempDir d;
  click_song(d / "song.wav", 60.0);
  const std::string out = (d / "out").string();
  fs::create_directories(out);
  std::vector<std::string> args = {bin(), "generate", (d / "song.wav").string(), "--model", kModel.string(),
                                   "-o", out + "/dance.glb", "--preview", out + "/dance.mp4", "--quiet"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, (d / "stderr.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  // ffmpeg's command line names the staged video, inside the output folder.
  bool running = false;
  for (int i = 0; i < 600 && !running; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    running = !processes_mentioning(out + "/.danceformer-stage-", static_cast<int>(::getpid())).empty() &&
              processes_mentioning(out + "/.danceformer-stage-", static_cast<int>(::getpid())).size() >= 1;
    int st = 0;
    if (::waitpid(pid, &st, WNOHANG) == pid) FAIL() << "generate ended before the preview: " << df::test::read_text(d / "stderr.txt");
  }
  ASSERT_TRUE(running) << "ffmpeg did not start";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // frames flowing
  ASSERT_EQ(::kill(pid, sig), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 128 + sig);
  const std::string err = df::test::read_text(d / "stderr.txt");
  EXPECT_NE(err.find("interrupted"), std::string::npos) << err;
  // No folder, no file, no process.
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(out)) left.push_back(e.path().filename().string());
  EXPECT_TRUE(left.empty()) << left.size() << " left, the first: " << (left.empty() ? "" : left[0]);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(processes_mentioning(out, static_cast<int>(::getpid())).empty()) << "a process still runs";
}

TEST(EverydayCli, SigtermDuringPreviewLeavesNoFolderAndNoProcess) { kill_during_preview(SIGTERM); }
TEST(EverydayCli, CtrlCDuringPreviewLeavesNoFolderAndNoProcess) { kill_during_preview(SIGINT); }

TEST(EverydayCli, PreviewWithoutFfmpegIsRefusedBeforeAnyWork) {
  TempDir d;
  click_song(d / "song.wav", 6.0);
  const auto r = df::test::run_program({"env", "PATH=/nonexistent", bin(), "generate", (d / "song.wav").string(), "--model",
                                        kModel.string(), "-o", (d / "dance.glb").string(), "--preview",
                                        (d / "dance.mp4").string()});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("needs ffmpeg"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(".danceformer-stage"), std::string::npos) << r.err;
  EXPECT_EQ(d.files(), std::vector<std::string>{"song.wav"});
}

TEST(EverydayCli, DidYouMean) {
  auto r = run_cli({"generat"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("did you mean 'generate'?"), std::string::npos) << r.err;
  r = run_cli({"generate", "--sed", "3"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("did you mean '--seed'?"), std::string::npos) << r.err;
  r = run_cli({"convert", "--fsp", "30", "a.json", "b.glb"});
  EXPECT_NE(r.err.find("did you mean '--fps'?"), std::string::npos) << r.err;
  r = run_cli({"generate", "song.ogg", "out.glb"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("did you mean '-o out.glb'?"), std::string::npos) << r.err;
}

TEST(EverydayCli, OutputDefaultsToDanceGlbAndAlsoTakesOneFile) {
  TempDir d;
  click_song(d / "song.wav", 8.0);
  // --also before the song: it takes one file, the song stays the song.
  auto r = run_cli({"generate", "--also", "a.json", "song.wav", "--model", kModel.string()}, d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(d / "dance.glb"));  // -o's default
  EXPECT_TRUE(fs::exists(d / "a.json"));
  r = run_cli({"generate", "song.wav", "--model", kModel.string(), "-o", "b.glb", "--also", "b.bvh", "--also", "b.json"},
              d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"b.glb", "b.bvh", "b.json"}) EXPECT_TRUE(fs::exists(d / f)) << f;
}

TEST(EverydayCli, HelpHasOneStyleOfDefaultsAndEveryOption) {
  for (const char* cmd : {"generate", "beats", "features", "convert", "fit", "prepare", "evaluate"}) {
    const auto r = run_cli({cmd, "--help"});
    ASSERT_EQ(r.exit_code, 0) << cmd;
    std::istringstream in(r.out);
    std::string line;
    while (std::getline(in, line)) {
      // Options column: "--name TYPE" never followed by "=default"; no "[40]" defaults.
      const auto name_end = line.find("  ", 2);
      const std::string opts = line.substr(0, name_end);
      if (opts.find("--") != std::string::npos) {
        EXPECT_EQ(opts.find('='), std::string::npos) << cmd << ": " << line;
      }
      EXPECT_EQ(line.find(" [2]"), std::string::npos) << cmd << ": " << line;
      EXPECT_EQ(line.find(" [40]"), std::string::npos) << cmd << ": " << line;
    }
  }
  const auto g = run_cli({"generate", "--help"});
  for (const char* s : {"--preview-size", "--preview-fps", "Opus", "M4A", "(default 60)", "(default dance.glb)"})
    EXPECT_NE(g.out.find(s), std::string::npos) << s;
}

// A long song on a terminal (script(1) gives generate a pty): the progress line names the stages
// that start after its 1.5 s delay, those without a fraction too; --quiet prints no line. 15
// minutes of clicks (3.3 s in all on 2 cores). Which stages start after the delay depends on the
// machine's speed (on this project's VMs the dance's stages began at 1.1 s once the decoding
// and the analysis ran on two threads), so each one's start is read off the run's own timing
// line, with 0.3 s to spare for the process's start and the line's rounding, and the stages
// that start later must be on the line; the export, last, always is. Which stage with a
// fraction is on the line when the delay ends, and whether one runs long enough for an ETA, is
// not required here; their text is ProgressLine's test.
TEST(EverydayCli, ProgressOnATerminalNamesEveryLateStage) {
  if (!df::test::have_program("script")) GTEST_SKIP() << "needs script(1) (util-linux) for a terminal";
  TempDir d;
  df::test::write_click_wav(d / "song.wav", 900, 60.0 / 128);
  auto under_tty = [&](const std::string& extra) {
    const std::string cmd = bin() + " generate " + (d / "song.wav").string() + " --model " + kModel.string() +
                            " -o " + (d / "dance.glb").string() + extra;
    return df::test::run_program({"script", "-qc", cmd, "/dev/null"});
  };
  const auto r = under_tty("");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  // Each stage's start from the timing line (the model loads beside the decoding).
  double model = 0, decode = 0, beats = 0, features = 0, st1 = 0, st2 = 0, curves = 0, cleanup = 0, bc = 0;
  const auto at = r.out.find("timing: model ");
  ASSERT_NE(at, std::string::npos) << r.out;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at,
                        "timing: model %lf s | decode %lf s | beats %lf s | features %lf s | stage 1 %lf s | "
                        "stage 2 %lf s | curves %lf s | cleanup %lf s | BC %lf s",
                        &model, &decode, &beats, &features, &st1, &st2, &curves, &cleanup, &bc),
            9)
      << r.out;
  const double dance = std::max(model, decode) + beats + features, motion = dance + st1 + st2 + curves,
               exported = motion + cleanup + bc;
  int required = 0;
  for (const auto& [stage, start] : {std::pair<const char*, double>{"\rdance (stages 1 and 2)", dance},
                                     {"\rmotion and cleanup", motion}, {"\rexport", exported}}) {
    if (start < 1.5 + 0.3) continue;
    ++required;
    EXPECT_NE(r.out.find(stage), std::string::npos) << stage + 1 << " (from " << start << " s) not on the line:\n" << r.out;
  }
  EXPECT_GE(required, 1) << "the 15 minutes should take longer than the delay:\n" << r.out;
  const auto q = under_tty(" --quiet");
  ASSERT_EQ(q.exit_code, 0) << q.out;
  for (const char* stage : {"\rdance (stages 1 and 2)", "\rmotion and cleanup", "\rexport"})
    EXPECT_EQ(q.out.find(stage), std::string::npos) << stage + 1 << " on the line with --quiet:\n" << q.out;
}

TEST(EverydayCli, ConvertReadsGeneratesCurvesAndKeepsTheFrameRate) {
  TempDir d;
  click_song(d / "song.wav", 8.0);
  auto r = run_cli({"generate", "song.wav", "--model", kModel.string(), "-o", "exact.glb", "--no-cleanup", "--also",
                    "dance.json", "--also", "gen.bvh"},
                   d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // generate's own .json: to .glb (the exact curves) and to .bvh (60 fps, as generate's .bvh).
  r = run_cli({"convert", "dance.json", "from_json.glb"}, d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_cli({"convert", "dance.json", "from_json.bvh"}, d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The exact .glb (a key per beat) to .bvh: 60 fps, not 30.
  r = run_cli({"convert", "exact.glb", "from_glb.bvh"}, d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto gen = df::io::read_motion(d / "gen.bvh");
  for (const char* f : {"from_json.bvh", "from_glb.bvh"}) {
    const auto c = df::io::read_motion(d / f);
    EXPECT_DOUBLE_EQ(c.fps, 60.0) << f;
    EXPECT_NEAR(c.num_frames(), gen.num_frames(), 1) << f;
    // The same motion as generate's own .bvh (BVH keeps 6 decimals).
    const int k = std::min(c.num_frames(), gen.num_frames()) / 2;
    EXPECT_TRUE(df::test::near(c.frames[k].root_translation_m, gen.frames[k].root_translation_m, 1e-4)) << f;
  }
  // The .glb from the .json has the same exact curves as generate's exact .glb.
  const auto a = df::io::read_motion(d / "exact.glb"), b = df::io::read_motion(d / "from_json.glb");
  ASSERT_EQ(a.num_frames(), b.num_frames());
  for (int k = 0; k < a.num_frames(); k += 37)
    EXPECT_TRUE(df::test::near(a.frames[k].root_translation_m, b.frames[k].root_translation_m, 1e-6)) << k;
}

}  // namespace

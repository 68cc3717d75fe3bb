// `danceformer beats` and `danceformer features` as a user runs them: output format, exit codes,
// messages, and no output file left behind on error.
#include <gtest/gtest.h>

#include <sys/resource.h>

#include <nlohmann/json.hpp>
#include <regex>

#include "../audio/wav_writer.h"
#include "test_util.h"

namespace df {
namespace {

using test::run_cli;
using test::TempDir;

std::filesystem::path click_song(const TempDir& dir, const std::string& name = "song.wav", int sr = 22050,
                                 int channels = 1, double seconds = 12.0) {
  const auto p = dir / name;
  test::write_wav16(p, test::interleave(test::click_track(seconds, sr, test::grid(0.5, 0.5, seconds - 0.3)), channels), sr,
                    channels);
  return p;
}

TEST(BeatsCli, PrintsTempoAndSixDecimalBeatTimes) {
  TempDir dir;
  const auto song = click_song(dir);
  const auto r = run_cli({"beats", song.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("tempo: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("BPM"), std::string::npos);
  std::istringstream in(r.out);
  std::string line;
  int n = 0;
  double prev = -1;
  const std::regex six(R"(^\d+\.\d{6}$)");
  while (std::getline(in, line)) {
    EXPECT_TRUE(std::regex_match(line, six)) << line;
    const double t = std::stod(line);
    EXPECT_GT(t, prev);
    prev = t;
    ++n;
  }
  EXPECT_GE(n, 18);
  // -o: the same times in the file, nothing on stdout
  const auto out = dir / "beats.txt";
  const auto r2 = run_cli({"beats", song.string(), "-o", out.string()});
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  EXPECT_TRUE(r2.out.empty());
  EXPECT_EQ(test::read_text(out), r.out);
}

TEST(BeatsCli, ReferencePrintsTheMirEvalScores) {
  TempDir dir;
  const auto song = click_song(dir, "song.wav", 22050, 1, 20.0);
  std::string ref;
  for (double t : test::grid(0.5, 0.5, 19.7)) ref += std::to_string(t) + "\n";
  test::write_text(dir / "ref.txt", ref);
  const auto r = run_cli({"beats", song.string(), "--reference", (dir / "ref.txt").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* k : {"F-measure", "Cemgil", "Goto", "P-score", "Correct Metric Level Total", "Any Metric Level Total",
                        "Information gain"}) {
    EXPECT_NE(r.err.find(k), std::string::npos) << k << "\n" << r.err;
  }
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.err, m, std::regex(R"(F-measure\s+([0-9.]+))")));
  EXPECT_GT(std::stod(m[1]), 0.8) << r.err;
  // a bad reference file fails before any output is written
  test::write_text(dir / "bad.txt", "1.0\nzzz\n");
  const auto bad = run_cli({"beats", song.string(), "--reference", (dir / "bad.txt").string(), "-o", (dir / "o.txt").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("bad.txt:2"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "o.txt"));
}

TEST(BeatsCli, BadInputFailsClearlyAndLeavesNoOutput) {
  TempDir dir;
  const auto out = dir / "out.txt";
  struct Case { std::string file; std::string expect; };
  test::write_text(dir / "text.wav", "just some text\n");
  test::write_text(dir / "empty.mp3", "");
  test::write_wav16(dir / "silence.wav", std::vector<float>(22050 * 4, 0.0f), 22050, 1);
  for (const Case& c : {Case{"missing.wav", "no such file"}, Case{"text.wav", "a text file, not audio"},
                        Case{"empty.mp3", "empty"}, Case{"silence.wav", "silent"}}) {
    const auto p = dir / c.file;
    const auto r = run_cli({"beats", p.string(), "-o", out.string()});
    EXPECT_EQ(r.exit_code, 2) << c.file << ": " << r.err;
    EXPECT_NE(r.err.find("error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(p.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.file;
  }
  EXPECT_EQ(dir.files().size(), 3u);  // the three inputs, no temporary left
  // silence with --bpm: a grid at that tempo
  const auto g = run_cli({"beats", (dir / "silence.wav").string(), "--bpm", "120"});
  EXPECT_EQ(g.exit_code, 0) << g.err;
  EXPECT_EQ(g.out.substr(0, 18), "0.000000\n0.500000\n");
  // usage errors: exit 1
  EXPECT_EQ(run_cli({"beats", (dir / "silence.wav").string(), "--bpm", "-4"}).exit_code, 1);
  EXPECT_EQ(run_cli({"beats"}).exit_code, 1);
  // unwritable output: exit 4
  const auto song = click_song(dir);
  const auto w = run_cli({"beats", song.string(), "-o", (dir / "no/such/dir/b.txt").string()});
  EXPECT_EQ(w.exit_code, 4) << w.err;
}

TEST(BeatsCli, OddFormatsWorkOrFailClearly) {
  TempDir dir;
  // 8 channels, 8 kHz, 192 kHz, 0.3 s: each exits 0 (beats) or 2 (a clear error), never crashes.
  const std::vector<std::filesystem::path> songs = {click_song(dir, "ch8.wav", 48000, 8, 6.0),
                                                    click_song(dir, "sr8k.wav", 8000, 1, 6.0),
                                                    click_song(dir, "sr192k.wav", 192000, 2, 6.0),
                                                    click_song(dir, "short.wav", 22050, 1, 0.3)};
  for (const auto& s : songs) {
    const auto r = run_cli({"beats", s.string()});
    EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 2) << s << " exit " << r.exit_code << ": " << r.err;
    if (r.exit_code == 0) {
      EXPECT_FALSE(r.out.empty()) << s;
    } else {
      EXPECT_NE(r.err.find(s.string()), std::string::npos) << r.err;
    }
    if (s.filename() != "short.wav") {
      EXPECT_EQ(r.exit_code, 0) << s << ": " << r.err;
    } else {
      EXPECT_EQ(r.exit_code, 2) << r.err;
      EXPECT_NE(r.err.find("too short"), std::string::npos) << r.err;
    }
  }
}

TEST(BeatsCli, TruncatedMp3WorksOrFailsClearly) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg to make the MP3";
  TempDir dir;
  const auto wav = click_song(dir, "src.wav", 44100, 2, 12.0);
  const auto mp3 = dir / "song.mp3";
  ASSERT_EQ(test::run_program({"ffmpeg", "-v", "error", "-y", "-i", wav.string(), "-c:a", "libmp3lame", "-b:a", "128k",
                               mp3.string()}).exit_code, 0);
  const std::string full = test::read_text(mp3);
  // Cut in the middle of a frame: the first ~6 s decode (a warning), the beats are tracked.
  test::write_text(dir / "half.mp3", full.substr(0, full.size() / 2 + 77));
  const auto half = run_cli({"beats", (dir / "half.mp3").string()});
  EXPECT_EQ(half.exit_code, 0) << half.err;
  EXPECT_FALSE(half.out.empty());
  // 300 bytes (the header and a frame or so): an error naming the file, or too short for beats.
  test::write_text(dir / "stump.mp3", full.substr(0, 300));
  const auto stump = run_cli({"beats", (dir / "stump.mp3").string()});
  EXPECT_EQ(stump.exit_code, 2) << stump.err;
  EXPECT_NE(stump.err.find("stump.mp3"), std::string::npos) << stump.err;
  EXPECT_NE(stump.err.find("truncated"), std::string::npos) << stump.err;
}

TEST(BeatsCli, TruncatedWavWorksWithAWarning) {
  TempDir dir;
  const auto wav = click_song(dir, "full.wav", 44100, 2, 12.0);
  const std::string full = test::read_text(wav);
  test::write_text(dir / "cut.wav", full.substr(0, full.size() / 2));
  const auto r = run_cli({"beats", (dir / "cut.wav").string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("cut.wav: the file is shorter than its header says"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("6.00 s of audio"), std::string::npos) << r.err;
}

TEST(BeatsCli, OneHourOfAudioInBoundedMemory) {
  // One hour of 8 kHz mono (57.6 MB of WAV) at 128 BPM. Decoding streams in 65536-frame blocks
  // (downmix and resample as it goes), so the peak is the 22.05 kHz mono float signal (318 MB)
  // plus the analysis (~0.25 KB per frame), independent of the input rate and channel count.
  TempDir dir;
  const int sr = 8000;
  const double seconds = 3600.0;
  test::write_wav16(dir / "hour.wav", test::click_track(seconds, sr, test::grid(0.5, 60.0 / 128, seconds - 0.5)), sr, 1);
  rusage before{};
  getrusage(RUSAGE_CHILDREN, &before);
  const auto r = run_cli({"beats", (dir / "hour.wav").string(), "-o", (dir / "b.txt").string()});
  rusage after{};
  getrusage(RUSAGE_CHILDREN, &after);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(test::read_text(dir / "b.txt"));
  std::size_t n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  EXPECT_NEAR(static_cast<double>(n), 128.0 * 60, 20.0);
  // ru_maxrss (KiB) of the largest child so far; this run's peak is at most that.
  const double peak_mb = static_cast<double>(after.ru_maxrss) / 1024.0;
  EXPECT_LT(peak_mb, 700.0) << "peak resident memory of `danceformer beats` on 1 h of audio";
  RecordProperty("peak_rss_mb", std::to_string(peak_mb));
  std::printf("peak RSS of danceformer beats on 1 h of 8 kHz mono: %.0f MB\n", peak_mb);
}

TEST(FeaturesCli, WritesBeatsAndStepVectors) {
  TempDir dir;
  const auto song = click_song(dir);
  const auto out = dir / "f.json";
  const auto r = run_cli({"features", song.string(), "-o", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(test::read_text(out));
  EXPECT_EQ(j["step_feature_dim"], 53);
  const auto beats = j["beat_times_s"].get<std::vector<double>>();
  ASSERT_GE(beats.size(), 10u);
  EXPECT_EQ(j["per_beat"].size(), beats.size());
  EXPECT_EQ(j["per_segment"].size(), beats.size() - 1);
  EXPECT_EQ(j["per_beat"][0].size(), 53u);
  EXPECT_NEAR(j["per_segment"][0][52].get<double>(), beats[1] - beats[0], 1e-6);
  // --beats FILE
  test::write_text(dir / "b.txt", "1.0\n2.0\n3.0\n");
  ASSERT_EQ(run_cli({"features", song.string(), "-o", out.string(), "--beats", (dir / "b.txt").string()}).exit_code, 0);
  const auto j2 = nlohmann::json::parse(test::read_text(out));
  EXPECT_EQ(j2["beat_times_s"].get<std::vector<double>>(), (std::vector<double>{1.0, 2.0, 3.0}));
  EXPECT_EQ(j2["beats_from"], "file");
  // --bpm
  ASSERT_EQ(run_cli({"features", song.string(), "-o", out.string(), "--bpm", "60"}).exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(test::read_text(out))["tempo_bpm"], 60.0);
}

TEST(FeaturesCli, ErrorsLeaveNoOutput) {
  TempDir dir;
  const auto song = click_song(dir);
  const auto out = dir / "f.json";
  EXPECT_EQ(run_cli({"features", song.string(), "-o", (dir / "f.txt").string()}).exit_code, 1);
  EXPECT_EQ(run_cli({"features", song.string()}).exit_code, 1);  // -o is required
  test::write_text(dir / "b.txt", "1.0\n");
  EXPECT_EQ(run_cli({"features", song.string(), "-o", out.string(), "--beats", (dir / "b.txt").string(), "--bpm", "90"}).exit_code, 1);
  const auto one = run_cli({"features", song.string(), "-o", out.string(), "--beats", (dir / "b.txt").string()});
  EXPECT_EQ(one.exit_code, 2);
  EXPECT_NE(one.err.find("at least two"), std::string::npos) << one.err;
  test::write_text(dir / "text.wav", "hello");
  const auto bad = run_cli({"features", (dir / "text.wav").string(), "-o", out.string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("text.wav"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace df

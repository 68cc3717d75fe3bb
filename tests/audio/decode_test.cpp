// load_audio on the formats and on bad input: every case works or fails with an input_error
// that names the file and the problem. Fixtures are made here, in a TempDir.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cstring>
#include <fstream>

#include "audio/audio.h"
#include "base/error.h"
#include "base/log.h"
#include "test_util.h"
#include "wav_writer.h"

namespace df::audio {
namespace {

using test::TempDir;

std::vector<float> tone(double seconds, int sr, double hz = 440.0, double amp = 0.5) {
  std::vector<float> y(static_cast<std::size_t>(seconds * sr));
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = static_cast<float>(amp * std::sin(2 * std::numbers::pi * hz * i / sr));
  return y;
}

// Expects load_audio to throw an input error whose message names the file and contains `what`.
void expect_input_error(const std::filesystem::path& p, const std::string& what) {
  try {
    load_audio(p);
    ADD_FAILURE() << p << ": no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput) << e.what();
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

TEST(Decode, MissingEmptyTextAndDirectory) {
  TempDir dir;
  expect_input_error(dir / "nope.wav", "no such file");
  test::write_text(dir / "empty.wav", "");
  expect_input_error(dir / "empty.wav", "empty");
  test::write_text(dir / "text.wav", "this is not audio, just text in a file named .wav\n");
  expect_input_error(dir / "text.wav", "a text file, not audio");
  expect_input_error(dir / "text.wav", "MP3");  // the message lists the supported formats
  // Binary junk: neither decoder opens it.
  std::string junk(4096, '\0');
  for (std::size_t i = 0; i < junk.size(); ++i) junk[i] = static_cast<char>((i * 2654435761u) >> 13);
  test::write_text(dir / "junk.wav", junk);
  expect_input_error(dir / "junk.wav", "not a supported audio file");
  expect_input_error(dir.path(), "directory");
}

TEST(Decode, DownmixesAndResamplesAnyRateAndChannelCount) {
  TempDir dir;
  struct Case { int sr, ch; };
  for (const Case c : {Case{8000, 1}, Case{44100, 2}, Case{48000, 8}, Case{192000, 2}, Case{22050, 1}}) {
    const auto p = dir / ("t" + std::to_string(c.sr) + "_" + std::to_string(c.ch) + ".wav");
    test::write_wav16(p, test::interleave(tone(2.0, c.sr), c.ch), c.sr, c.ch);
    const Audio a = load_audio(p);
    EXPECT_EQ(a.sample_rate_hz, 22050.0);
    EXPECT_NEAR(a.duration_s, 2.0, 1e-9) << p;
    EXPECT_EQ(a.samples.size(), 44100u) << p;  // ceil(n * 22050 / sr)
    // The 440 Hz tone survives resampling with its level (RMS 0.5 / sqrt 2) away from the edges.
    double rms = 0;
    for (std::size_t i = 2000; i < 42000; ++i) rms += a.samples[i] * a.samples[i];
    rms = std::sqrt(rms / 40000);
    EXPECT_NEAR(rms, 0.5 / std::sqrt(2.0), 0.01) << p;
  }
}

TEST(Decode, StereoIsTheChannelMean) {
  TempDir dir;
  std::vector<float> lr;
  for (int i = 0; i < 22050; ++i) {
    lr.push_back(0.5f);
    lr.push_back(-0.25f);
  }
  test::write_wav16(dir / "s.wav", lr, 22050, 2);
  const Audio a = load_audio(dir / "s.wav");
  ASSERT_EQ(a.samples.size(), 22050u);
  EXPECT_NEAR(a.samples[100], 0.125f, 1e-4);
}

TEST(Decode, LongerThanTheLimitFailsClearly) {
  TempDir dir;
  test::write_wav16(dir / "long.wav", tone(3.0, 8000), 8000, 1);
  try {
    load_audio(dir / "long.wav", 22050.0, 2.0);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("longer than"), std::string::npos) << e.what();
  }
}

TEST(Decode, CompressedFormatsAndATruncatedMp3) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg to make the fixtures";
  TempDir dir;
  test::write_wav16(dir / "src.wav", test::interleave(tone(4.0, 44100), 2), 44100, 2);
  struct Fmt { const char* ext; std::vector<std::string> args; };
  const std::vector<Fmt> fmts = {{"flac", {}}, {"ogg", {"-c:a", "libvorbis"}}, {"opus", {"-c:a", "libopus"}},
                                 {"mp3", {"-c:a", "libmp3lame", "-b:a", "128k"}}};
  for (const auto& f : fmts) {
    const auto out = dir / (std::string("song.") + f.ext);
    std::vector<std::string> cmd = {"ffmpeg", "-v", "error", "-y", "-i", (dir / "src.wav").string()};
    cmd.insert(cmd.end(), f.args.begin(), f.args.end());
    cmd.push_back(out.string());
    const auto r = test::run_program(cmd);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const Audio a = load_audio(out);
    EXPECT_NEAR(a.duration_s, 4.0, 0.1) << f.ext;  // MP3 / Opus add encoder padding
    EXPECT_EQ(a.sample_rate_hz, 22050.0);
  }
  // Truncated MP3: half of the bytes decode to about half of the audio (works); a 300-byte
  // stump fails clearly or decodes the little it holds: neither crashes.
  const auto full = test::read_text(dir / "song.mp3");
  test::write_text(dir / "half.mp3", full.substr(0, full.size() / 2));
  const Audio half = load_audio(dir / "half.mp3");
  EXPECT_NEAR(half.duration_s, 2.0, 0.3);
  test::write_text(dir / "stump.mp3", full.substr(0, 300));
  try {
    const Audio s = load_audio(dir / "stump.mp3");
    EXPECT_LT(s.duration_s, 0.5);
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("stump.mp3"), std::string::npos) << e.what();
  }
}

// Makes `out` from `src` with the ffmpeg CLI (the test's fixtures are made, not committed).
void ffmpeg_make(const std::filesystem::path& src, const std::filesystem::path& out, std::vector<std::string> args) {
  std::vector<std::string> cmd = {"ffmpeg", "-v", "error", "-y", "-i", src.string()};
  cmd.insert(cmd.end(), args.begin(), args.end());
  cmd.push_back(out.string());
  const auto r = test::run_program(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

// Decoding on several threads (load_audio's decode_threads; docs/AUDIO.md) gives the samples of
// the decoding on one thread, bit for bit: on the bundled example (Ogg Vorbis whose seeks land
// 448 frames early), on FLAC and WAV made here, in 2 and 3 parts; and where no seam can be
// matched (digital silence: every position matches) the decoding falls back to one thread.
TEST(Decode, SeveralThreadsGiveTheSamplesOfOne) {
  const std::filesystem::path example = test::source_dir() / "samples" / "sectoid_metal_madness_excerpt.ogg";
  ASSERT_TRUE(std::filesystem::exists(example)) << example;
  TempDir dir;
  std::vector<float> y = tone(40.0, 44100, 220.0, 0.3);
  for (std::size_t i = 0; i < y.size(); ++i) y[i] += static_cast<float>(0.2 * std::sin(0.37 * static_cast<double>(i) + 1e-5 * i * i / 44100.0));
  test::write_wav16(dir / "tone.wav", test::interleave(y, 2), 44100, 2);
  std::vector<std::filesystem::path> files = {example, dir / "tone.wav"};
  if (test::have_program("ffmpeg")) {
    ffmpeg_make(dir / "tone.wav", dir / "tone.flac", {});
    files.push_back(dir / "tone.flac");
  }
  for (const auto& f : files) {
    const Audio one = load_audio(f, kAnalysisRateHz, kMaxAudioDurationS, nullptr, 1);
    EXPECT_EQ(one.decode_parts, 1) << f;
    for (int threads : {2, 3}) {
      const Audio many = load_audio(f, kAnalysisRateHz, kMaxAudioDurationS, nullptr, threads);
      EXPECT_EQ(many.decode_parts, threads) << f;  // 30 and 40 s: parts of at least 8 s
      ASSERT_EQ(many.samples.size(), one.samples.size()) << f;
      EXPECT_EQ(std::memcmp(many.samples.data(), one.samples.data(), one.samples.size() * sizeof(float)), 0)
          << f << " in " << threads << " parts";
      EXPECT_EQ(many.duration_s, one.duration_s) << f;
    }
  }
  // 20 s of digital silence: the seams match everywhere, so none is trusted.
  test::write_wav16(dir / "silence.wav", std::vector<float>(20 * 44100, 0.0f), 44100, 1);
  const Audio quiet = load_audio(dir / "silence.wav", kAnalysisRateHz, kMaxAudioDurationS, nullptr, 2);
  EXPECT_EQ(quiet.decode_parts, 1);
  EXPECT_EQ(quiet.samples.size(), static_cast<std::size_t>(20 * 22050));
  EXPECT_NEAR(quiet.duration_s, 20.0, 1e-9);
  // A part shorter than 8 s is not made: 10 s decodes in one part whatever is asked.
  test::write_wav16(dir / "short.wav", tone(10.0, 44100), 44100, 1);
  EXPECT_EQ(load_audio(dir / "short.wav", kAnalysisRateHz, kMaxAudioDurationS, nullptr, 4).decode_parts, 1);
  EXPECT_THROW(load_audio(dir / "short.wav", kAnalysisRateHz, kMaxAudioDurationS, nullptr, -1), df::Error);
}

// Captures what load_audio logs.
struct LogCapture {
  std::vector<std::string> lines;
  LogCapture() {
    df::set_log_callback([this](df::LogLevel, const std::string& m) { lines.push_back(m); });
  }
  ~LogCapture() {
    df::set_log_callback([](df::LogLevel l, const std::string& m) {
      if (l >= df::LogLevel::kWarn) df::write_stderr(std::string(l == df::LogLevel::kWarn ? "warning: " : "error: ") + m + "\n");
    });
  }
  std::string all() const {
    std::string s;
    for (const auto& l : lines) s += l + "\n";
    return s;
  }
};

// What libsndfile cannot open (M4A/AAC) or stops in (its Opus decoder ends
// early on some files) is decoded whole through FFmpeg; a file cut short is used with a warning
// that says how much decoded.
TEST(Decode, FfmpegDecodesM4aAndOpusWhole) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg to make the fixtures";
  if (!have_ffmpeg_decoder()) GTEST_SKIP() << "this build has no FFmpeg libraries (libavformat-dev ...)";
  TempDir dir;
  test::write_wav16(dir / "src.wav", test::interleave(tone(20.0, 44100), 2), 44100, 2);
  for (const char* ext : {"m4a", "opus", "aac", "wma"}) {
    const auto out = dir / (std::string("song.") + ext);
    ffmpeg_make(dir / "src.wav", out, {});
    LogCapture log;
    const Audio a = load_audio(out);
    EXPECT_NEAR(a.duration_s, 20.0, 0.1) << ext;
    EXPECT_TRUE(log.lines.empty()) << ext << ": " << log.all();
    double rms = 0;
    for (std::size_t i = 22050; i < 22050 * 19; ++i) rms += a.samples[i] * a.samples[i];
    EXPECT_NEAR(std::sqrt(rms / (22050.0 * 18)), 0.5 / std::sqrt(2.0), 0.02) << ext;
  }
}

TEST(Decode, CutShortFilesWarnHowMuchWasUsed) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg to make the fixtures";
  TempDir dir;
  test::write_wav16(dir / "src.wav", test::interleave(tone(20.0, 44100), 2), 44100, 2);
  for (const char* ext : {"ogg", "opus", "mp3", "flac"}) {
    const auto out = dir / (std::string("song.") + ext);
    ffmpeg_make(dir / "src.wav", out, {});
    const auto full = test::read_text(out);
    const auto half = dir / (std::string("half.") + ext);
    test::write_text(half, full.substr(0, full.size() / 2));
    LogCapture log;
    const Audio a = load_audio(half);
    EXPECT_GT(a.duration_s, 5.0) << ext;
    EXPECT_LT(a.duration_s, 15.0) << ext;
    ASSERT_EQ(log.lines.size(), 1u) << ext << ": " << log.all();
    EXPECT_NE(log.lines[0].find(half.string()), std::string::npos) << log.lines[0];
    EXPECT_NE(log.lines[0].find("truncated?"), std::string::npos) << log.lines[0];
    char used[32];
    std::snprintf(used, sizeof used, "%g s", a.duration_s);
    EXPECT_NE(log.lines[0].find(used), std::string::npos) << log.lines[0] << " (want " << used << ")";
  }
}

// A cut-short WAV long enough to be decoded in parts (libsndfile shrinks its frame count to the
// data present, so only its log says it was cut) warns as on one thread, with the same samples.
TEST(Decode, ACutShortWavDecodedInPartsStillWarns) {
  TempDir dir;
  // Not a pure tone: 440 Hz at 44.1 kHz repeats exactly every 2 205 samples, so its seams would
  // match in several places and the decoding would (rightly) fall back to one thread.
  std::vector<float> y = tone(24.0, 44100, 220.0, 0.3);
  for (std::size_t i = 0; i < y.size(); ++i) y[i] += static_cast<float>(0.2 * std::sin(0.37 * static_cast<double>(i) + 1e-5 * i * i / 44100.0));
  test::write_wav16(dir / "src.wav", test::interleave(y, 2), 44100, 2);
  const auto full = test::read_text(dir / "src.wav");
  test::write_text(dir / "cut.wav", full.substr(0, 44 + 21 * 44100 * 4));  // the header and 21 s of 24
  for (int threads : {1, 2, 3}) {
    LogCapture log;
    const Audio a = load_audio(dir / "cut.wav", kAnalysisRateHz, kMaxAudioDurationS, nullptr, threads);
    EXPECT_NEAR(a.duration_s, 21.0, 0.01) << threads;
    EXPECT_EQ(a.decode_parts, std::min(threads, 2)) << threads;  // 21 s: two parts of at least 8 s
    ASSERT_EQ(log.lines.size(), 1u) << threads << ": " << log.all();
    EXPECT_NE(log.lines[0].find("truncated?"), std::string::npos) << log.lines[0];
  }
}

TEST(Decode, TextNamedMp3IsOneClearError) {
  TempDir dir;
  test::write_text(dir / "notes.mp3", "# Some notes\nThis file is text, renamed .mp3 by mistake.\n");
  expect_input_error(dir / "notes.mp3", "a text file, not audio");
}

}  // namespace
}  // namespace df::audio

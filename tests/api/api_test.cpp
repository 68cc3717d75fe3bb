// The public C++ API (include/danceformer/danceformer.h) in process: the same dance as
// `danceformer generate`, what it reports, and bad input raising the public exceptions with the
// command line's messages. The installed package is tested by tests/install/install_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <tuple>
#include <string>

#include <danceformer/danceformer.h>

#include "audio/audio.h"
#include "../audio/wav_writer.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "motion/clip.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace fs = std::filesystem;
using df::test::run_cli;
using df::test::TempDir;

namespace {

fs::path example_song() { return df::test::source_dir() / "samples" / "sectoid_metal_madness_excerpt.ogg"; }
fs::path default_model() { return df::test::source_dir() / "models" / "danceformer-default.dfm"; }

danceformer::GenerateOptions with_model(danceformer::GenerateOptions o = {}) {
  o.model_path = default_model();
  return o;
}

// The largest distance (m) between the joints of two motions at the frames both have.
double max_joint_distance(const std::vector<danceformer::JointPositions>& a, const df::motion::MotionClip& b) {
  const auto pb = df::motion::joint_positions(df::motion::smpl_skeleton(), b);
  EXPECT_EQ(a.size(), pb.size());
  double m = 0;
  for (size_t f = 0; f < std::min(a.size(), pb.size()); ++f)
    for (int j = 0; j < danceformer::kNumJoints; ++j) {
      const auto& p = a[f][static_cast<size_t>(j)];
      m = std::max(m, std::hypot(p[0] - pb[f][j].x, p[1] - pb[f][j].y, p[2] - pb[f][j].z));
    }
  return m;
}

// The "error: ..." line of a failed command.
std::string cli_error(const df::test::CliResult& r) {
  const auto at = r.err.rfind("error: ");
  if (at == std::string::npos) return "";
  std::string m = r.err.substr(at + 7);
  while (!m.empty() && m.back() == '\n') m.pop_back();
  return m;
}

}  // namespace

TEST(Api, GenerateMakesTheCommandsDance) {
  TempDir d;
  const danceformer::Dance dance = danceformer::generate(example_song(), with_model());
  dance.save(d / "api.glb");
  dance.save(d / "api.json");
  const auto r = run_cli({"generate", example_song().string(), "--model", default_model().string(), "--seed", "1",
                          "-o", (d / "cli.glb").string(), "--also", (d / "cli.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // One code path: the same bytes.
  EXPECT_EQ(df::test::read_text(d / "api.glb"), df::test::read_text(d / "cli.glb"));
  EXPECT_EQ(df::test::read_text(d / "api.json"), df::test::read_text(d / "cli.json"));
  // The joint positions are what the file plays (float32 in the .glb: well under 1 mm).
  const df::motion::MotionClip cli = df::io::read_motion(d / "cli.glb");
  EXPECT_LT(max_joint_distance(dance.joint_positions(cli.fps), cli), 1e-4);
  // What it reports.
  const auto raw = df::io::read_curves_json(d / "cli.json");
  EXPECT_EQ(dance.key_times(), raw.beat_times_s);
  EXPECT_DOUBLE_EQ(dance.duration_s(), raw.beat_times_s.back());
  EXPECT_NEAR(dance.song_duration_s(), 30.0, 0.05);
  EXPECT_NEAR(dance.duration_s(), dance.song_duration_s() - 1e-3, 1e-9);
  EXPECT_GT(dance.beat_times().size(), 40u);
  EXPECT_NEAR(dance.tempo_bpm(), 151, 3);
  EXPECT_EQ(dance.fps(), 60);
  EXPECT_EQ(std::string(danceformer::joint_names()[0]), "Pelvis");
  EXPECT_EQ(danceformer::joint_parents()[0], -1);
  EXPECT_EQ(danceformer::version(), "0.1.0");
  // joint_positions_at is the dense motion interpolated; frames at k / fps are the frames.
  const auto frames = dance.joint_positions(60);
  const auto at = dance.joint_positions_at(100.0 / 60);
  for (int j = 0; j < danceformer::kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(at[static_cast<size_t>(j)][static_cast<size_t>(c)], frames[100][static_cast<size_t>(j)][static_cast<size_t>(c)], 1e-12);
  // y up, metres: in the median frame the lowest joint is at the floor and the head 1-1.9 m
  // above it (the dance has low moves: no bound on every frame).
  std::vector<double> low, stature;
  for (const auto& f : frames) {
    double m = f[0][1];
    for (const auto& p : f) m = std::min(m, p[1]);
    low.push_back(m);
    stature.push_back(f[15][1] - m);
  }
  std::nth_element(low.begin(), low.begin() + low.size() / 2, low.end());
  std::nth_element(stature.begin(), stature.begin() + stature.size() / 2, stature.end());
  EXPECT_NEAR(low[low.size() / 2], 0.0, 0.05);
  EXPECT_GT(stature[stature.size() / 2], 1.0);
  EXPECT_LT(stature[stature.size() / 2], 1.9);
  // Another frame rate of the sampling: floor(duration * fps) + 1 frames.
  EXPECT_EQ(dance.joint_positions(25).size(), static_cast<size_t>(std::floor(dance.duration_s() * 25)) + 1);
}

// The shipped model standardises the music features over the song (docs/MODEL.md "Song-scoped
// features"): the same song recorded at half and at a quarter of the level gives the same dance.
// Measured: 1.3 mm mean, 4.8 cm largest joint distance (a foot plant decided a frame apart);
// the model before, fed the raw features: 0.33 m mean, 0.78 m largest.
TEST(Api, TheSameSongAtAnotherLevelGivesTheSameDance) {
  TempDir d;
  const df::audio::Audio a = df::audio::load_audio(example_song());
  for (const float level : {0.5f, 0.25f}) {
    std::vector<float> x = a.samples;
    for (float& v : x) v *= level;
    df::test::write_wav16(d / ("level" + std::to_string(level) + ".wav"), x, static_cast<int>(a.sample_rate_hz), 1);
  }
  const auto loud = danceformer::generate(d / ("level" + std::to_string(0.5f) + ".wav"), with_model()).joint_positions(30);
  const auto quiet = danceformer::generate(d / ("level" + std::to_string(0.25f) + ".wav"), with_model()).joint_positions(30);
  ASSERT_EQ(loud.size(), quiet.size());
  double sum = 0, worst = 0;
  for (size_t f = 0; f < loud.size(); ++f)
    for (int j = 0; j < danceformer::kNumJoints; ++j) {
      const auto& p = loud[f][static_cast<size_t>(j)];
      const auto& q = quiet[f][static_cast<size_t>(j)];
      const double e = std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
      sum += e;
      worst = std::max(worst, e);
    }
  const double mean = sum / static_cast<double>(loud.size() * danceformer::kNumJoints);
  std::printf("joint distance between the two levels: mean %.5f m, largest %.5f m\n", mean, worst);
  EXPECT_LT(mean, 0.005);
  EXPECT_LT(worst, 0.2);
}

TEST(Api, OptionsAreTheCommandsOptions) {
  TempDir d;
  danceformer::GenerateOptions o = with_model();
  o.seed = 7;
  o.fps = 30;
  o.cleanup = false;
  const danceformer::Dance dance = danceformer::generate(example_song(), o);
  dance.save(d / "api.bvh", {"mixamo", false});
  dance.save(d / "api.glb", {"smpl", true});
  const auto r = run_cli({"generate", example_song().string(), "--model", default_model().string(), "--seed", "7",
                          "--fps", "30", "--no-cleanup", "--rig", "mixamo", "-o", (d / "cli.bvh").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(df::test::read_text(d / "api.bvh"), df::test::read_text(d / "cli.bvh"));
  const auto b = run_cli({"generate", example_song().string(), "--model", default_model().string(), "--seed", "7",
                          "--fps", "30", "--no-cleanup", "--bake", "-o", (d / "cli.glb").string()});
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(df::test::read_text(d / "api.glb"), df::test::read_text(d / "cli.glb"));
  // Given beats, as --beats.
  danceformer::GenerateOptions g = with_model();
  g.beat_times = {1, 2, 3, 4, 5, 6, 7, 8};
  const danceformer::Dance given = danceformer::generate(example_song(), g);
  EXPECT_EQ(given.beat_times(), g.beat_times);
  EXPECT_EQ(given.tempo_bpm(), 0);
}

TEST(Api, AnUneditedKeyPoseFileGivesTheSameDance) {
  TempDir d;
  danceformer::GenerateOptions o = with_model();
  o.seed = 3;
  const danceformer::Dance a = danceformer::generate(example_song(), o);
  a.save(d / "a.json");
  a.save(d / "a.glb");
  danceformer::GenerateOptions k = with_model();
  k.seed = 3;
  k.keyposes = d / "a.json";
  const danceformer::Dance b = danceformer::generate(example_song(), k);
  b.save(d / "b.glb");
  EXPECT_EQ(df::test::read_text(d / "a.glb"), df::test::read_text(d / "b.glb"));
  const auto pa = a.joint_positions(60), pb = b.joint_positions(60);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t f = 0; f < pa.size(); ++f) ASSERT_EQ(pa[f], pb[f]) << f;
}

TEST(Api, BadInputRaisesTheCommandsErrors) {
  TempDir d;
  // A missing song: InputError, the command's message, exit code 2.
  try {
    danceformer::generate(d / "missing.mp3", with_model());
    FAIL() << "no error";
  } catch (const danceformer::InputError& e) {
    EXPECT_EQ(e.exit_code(), 2);
    EXPECT_NE(std::string(e.what()).find("missing.mp3"), std::string::npos) << e.what();
    const auto r = run_cli({"generate", (d / "missing.mp3").string(), "--model", default_model().string(), "-o",
                            (d / "x.glb").string()});
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_EQ(cli_error(r), e.what());
  }
  // A corrupt model: ModelError with the command's message.
  df::test::write_text(d / "corrupt.dfm", "DFMODEL this is not a model file");
  danceformer::GenerateOptions bad_model;
  bad_model.model_path = d / "corrupt.dfm";
  try {
    danceformer::generate(example_song(), bad_model);
    FAIL() << "no error";
  } catch (const danceformer::ModelError& e) {
    EXPECT_EQ(e.kind(), danceformer::Error::Kind::kModel);
    const auto r = run_cli({"generate", example_song().string(), "--model", (d / "corrupt.dfm").string(), "-o",
                            (d / "x.glb").string()});
    EXPECT_EQ(r.exit_code, 3);
    EXPECT_EQ(cli_error(r), e.what());
  }
  // Bad options: UsageError, as --fps 0 / --bpm -1 say.
  for (auto [field, value, cli_flag] : {std::tuple{"fps", 0.0, "--fps"}, {"bpm", -1.0, "--bpm"}}) {
    danceformer::GenerateOptions o = with_model();
    (std::string(field) == "fps" ? o.fps : o.bpm) = value;
    try {
      danceformer::generate(example_song(), o);
      FAIL() << "no error for " << field;
    } catch (const danceformer::UsageError& e) {
      const auto r = run_cli({"generate", example_song().string(), cli_flag, field == std::string("fps") ? "0" : "-1",
                              "-o", (d / "x.glb").string()});
      EXPECT_EQ(r.exit_code, 1);
      EXPECT_EQ(cli_error(r), e.what());
      EXPECT_NE(std::string(e.what()).find(cli_flag), std::string::npos) << e.what();
    }
  }
  // Every error is a std::exception too.
  danceformer::GenerateOptions both = with_model();
  both.bpm = 120;
  both.beat_times = {1, 2, 3};
  try {
    danceformer::generate(example_song(), both);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_STREQ(e.what(), "--bpm and --beats exclude each other");
  }
  EXPECT_THROW(danceformer::generate("", with_model()), danceformer::UsageError);
  // Saving: an unknown extension or rig, a folder that does not exist.
  const danceformer::Dance dance = danceformer::generate(example_song(), with_model());
  EXPECT_THROW(dance.save(d / "x.mp3"), danceformer::UsageError);
  EXPECT_THROW(dance.save(d / "x.glb", {"blender", false}), danceformer::UsageError);
  EXPECT_THROW(dance.save(d / "no" / "such" / "x.glb"), danceformer::OutputError);
  EXPECT_TRUE(d.files().size() == 1) << "only corrupt.dfm";
  EXPECT_THROW(dance.joint_positions(0), danceformer::UsageError);
  EXPECT_THROW(dance.joint_positions_at(std::nan("")), danceformer::UsageError);
}

TEST(Api, TheDefaultModelIsFoundBesideTheLibrary) {
  // build/lib/libdanceformer.so -> build/share/danceformer/danceformer-default.dfm (the install's layout).
  const fs::path p = danceformer::default_model_path();
  EXPECT_EQ(p.filename(), "danceformer-default.dfm");
  EXPECT_TRUE(fs::exists(p)) << p;
}

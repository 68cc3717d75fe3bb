// The trainer: schedule, statistics, checkpoint integrity, kill -9 + --resume equality, and
// two data-parallel processes on 127.0.0.1 (docs/TRAINING.md).
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <functional>
#include <sstream>

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "base/error.h"
#include "base/file.h"
#include "data/dataset.h"
#include "model/formats.h"
#include "model/generator.h"
#include "nn/torch_model.h"
#include "options_checks.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "data/frame_data.h"
#include "train/trainer.h"

extern char** environ;

namespace df::train {
namespace {

namespace fs = std::filesystem;
using data::PairFrames;
using test::write_click_wav;
using data::pair_frame_count;
using data::pair_frame_data;
using data::shifted_frame_features;

// A small synthetic dataset: smooth motion driven by the "music" so there is something to learn.
data::Dataset synthetic_dataset(int train_pairs = 4, int val_pairs = 1, int beats = 24) {
  data::Dataset ds;
  ds.header.format = "synthetic";
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0, 0.1f);
  for (int p = 0; p < train_pairs + val_pairs; ++p) {
    data::PairRecord r;
    r.name = "pair" + std::to_string(p);
    r.split = p < train_pairs ? "train" : "val";
    const double phase = 0.7 * p;
    for (int i = 0; i < beats; ++i) {
      r.beat_times_s.push_back(0.5 * i);
      audio::StepFeatures f{};
      for (int k = 0; k < audio::kStepFeatureDim; ++k)
        f[static_cast<std::size_t>(k)] = std::sin(0.3f * i * (1 + k % 5) + static_cast<float>(phase)) + noise(rng);
      r.per_beat.push_back(f);
      if (i + 1 < beats) r.per_segment.push_back(f);
      motion::Pose pose;
      pose.root_translation_m = {0.1 * std::sin(0.3 * i + phase), 0.9, 0.05 * i};
      for (int j = 0; j < motion::kNumJoints; ++j)
        pose.local_rotations[static_cast<std::size_t>(j)] =
            motion::from_axis_angle(motion::Vec3{1, 0, 0}, 0.3 * std::sin(0.3 * i + phase + j));
      r.key_poses.push_back(pose);
    }
    for (int i = 0; i + 1 < beats; ++i) {
      std::array<curves::TcbParams, curves::kNumCurves> seg;
      for (int c = 0; c < curves::kNumCurves; ++c) {
        seg[static_cast<std::size_t>(c)] = curves::default_params();
        seg[static_cast<std::size_t>(c)].tension = 0.2 * std::sin(0.3 * i + c);
      }
      r.segments.push_back(seg);
    }
    r.motion.fps = 30;
    r.motion.frames = r.key_poses;
    ds.pairs.push_back(std::move(r));
  }
  return ds;
}


// The synthetic dataset with songs (Curve-to-Frames reads the music from them) and a dense
// 30 fps motion of 2 s per pair that follows the clicks: the arms swing with the click period.
data::Dataset synthetic_dataset_with_songs(const fs::path& dir) {
  data::Dataset ds = synthetic_dataset(4, 1, 8);
  for (std::size_t p = 0; p < ds.pairs.size(); ++p) {
    auto& r = ds.pairs[p];
    const double period = 0.3 + 0.1 * static_cast<double>(p);
    r.audio_path = (dir / ("song" + std::to_string(p) + ".wav")).string();
    write_click_wav(r.audio_path, 3.0, period, {.first_s = 0.1, .click_s = 0.05, .decay_s = 0.02});
    r.motion_start_s = 0.25;
    r.motion.fps = 30;
    r.motion.frames.clear();
    for (int k = 0; k <= 60; ++k) {
      const double t = k / 30.0;
      motion::Pose pose;
      pose.root_translation_m = {0.05 * std::sin(2 * M_PI * t / period), 0.9, 0};
      for (int j : {16, 17, 18, 19})
        pose.local_rotations[static_cast<std::size_t>(j)] =
            motion::from_axis_angle(motion::Vec3{0, 0, 1}, 0.5 * std::sin(2 * M_PI * (t + 0.25) / period));
      r.motion.frames.push_back(pose);
    }
  }
  return ds;
}

std::string bin() {
  const char* b = std::getenv("DANCEFORMER_BIN");
  return b ? b : "";
}

// The l2_1 and l2_2 of every progress line of a train.log.
std::vector<std::array<double, 2>> logged_l2(const fs::path& log) {
  std::vector<std::array<double, 2>> out;
  std::istringstream in(test::read_text(log));
  for (std::string line; std::getline(in, line);) {
    const auto a = line.find(" l2_1 "), b = line.find(" l2_2 ");
    if (line.rfind("step ", 0) != 0 || a == std::string::npos || b == std::string::npos) continue;
    out.push_back({std::stod(line.substr(a + 6)), std::stod(line.substr(b + 6))});
  }
  return out;
}

// Common tiny-run arguments.
std::vector<std::string> tiny_args(const fs::path& data, const fs::path& out, int steps) {
  return {"train", "--data", data.string(), "--out", out.string(), "--size", "tiny", "--steps",
          std::to_string(steps), "--batch", "4", "--crop", "8", "--checkpoint-every", "4", "--val-every", "0",
          "--log-every", "2", "--threads", "1", "--seed", "5", "--no-free-running-val"};
}

// Spawns the CLI with extra environment variables; returns the pid (stdout/stderr to files).
pid_t spawn_cli(const std::vector<std::string>& args, const std::vector<std::string>& extra_env,
                const fs::path& log_prefix) {
  std::vector<std::string> argv_s{bin()};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) {
    const std::string s = *e;
    if (s.rfind("RANK=", 0) == 0 || s.rfind("WORLD_SIZE=", 0) == 0 || s.rfind("MASTER_", 0) == 0) continue;
    env_s.push_back(s);
  }
  env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  const std::string out = log_prefix.string() + ".out", err = log_prefix.string() + ".err";
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

int wait_exit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::vector<std::uint8_t> bytes_of(const fs::path& p) { return read_file_bytes(p); }

// Largest |a - b| and |a - init| over all generator tensors of two model files.
struct Diff {
  double max_abs = 0, l2 = 0;
};
Diff param_diff(const fs::path& a, const fs::path& b) {
  const nn::Model ma = nn::load_model_file(a), mb = nn::load_model_file(b);
  const auto na = ma.named_tensors(), nb = mb.named_tensors();
  Diff d;
  EXPECT_EQ(na.size(), nb.size());
  for (std::size_t i = 0; i < na.size() && i < nb.size(); ++i) {
    if (na[i].first.find("running") != std::string::npos || na[i].first.find("num_batches") != std::string::npos)
      continue;  // parameters only
    const auto x = (na[i].second - nb[i].second).abs();
    d.max_abs = std::max(d.max_abs, x.max().item<double>());
    d.l2 += x.pow(2).sum().item<double>();
  }
  d.l2 = std::sqrt(d.l2);
  return d;
}

int free_port() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  const int port = ntohs(a.sin_port);
  close(s);
  return port;
}

TEST(TrainOptions, EachBadValueIsRefusedByName) {
  using df::train::TrainOptions;
  EXPECT_NO_THROW(TrainOptions{}.validate());
  const std::vector<std::pair<std::function<void(TrainOptions&)>, std::string>> cases = {
      {[](TrainOptions& o) { o.steps = -1; }, "--steps"},
      {[](TrainOptions& o) { o.until = -2; }, "--until"},
      {[](TrainOptions& o) { o.batch = 0; }, "--batch"},
      {[](TrainOptions& o) { o.crop = 1; }, "--crop"},
      {[](TrainOptions& o) { o.lr = -1e-4; }, "--lr"},
      {[](TrainOptions& o) { o.lr = std::nan(""); }, "--lr"},
      {[](TrainOptions& o) { o.lambda_adv = -0.1; }, "--lambda-adv"},
      {[](TrainOptions& o) { o.lambda_motion = -1; }, "--lambda-motion"},
      {[](TrainOptions& o) { o.lambda_offsets = -1; }, "--lambda-offsets"},
      {[](TrainOptions& o) {
         o.lambda_offsets = 1;
         o.normalize_targets = false;
       },
       "--lambda-offsets"},
      {[](TrainOptions& o) {
         o.offsets_coarse_only = true;
         o.lambda_offsets = 1;
       },
       "--offsets-coarse-only"},
      {[](TrainOptions& o) {
         o.offsets_coarse_only = true;
         o.key_grids = 2;
       },
       "--offsets-coarse-only"},
      {[](TrainOptions& o) {
         o.lambda_offsets = 1;
         o.stage = df::train::Stages::kFirst;
       },
       "--lambda-offsets"},
      {[](TrainOptions& o) { o.checkpoint_every = -1; }, "--checkpoint-every"},
      {[](TrainOptions& o) { o.log_every = 0; }, "--log-every"},
      {[](TrainOptions& o) { o.threads = -1; }, "--threads"},
      {[](TrainOptions& o) { o.sampled_max = 1.5; }, "scheduled sampling p"},
      {[](TrainOptions& o) { o.dropout = 1; }, "--dropout"},
      {[](TrainOptions& o) { o.key_grids = 0; }, "--key-grids"},
      {[](TrainOptions& o) {
         o.key_grids = 2;
         o.stage = df::train::Stages::kFirst;
         o.variant = "curve_to_frames";
       },
       "--key-grids"},
  };
  for (const auto& [set, name] : cases) {
    TrainOptions o;
    set(o);
    df::test::expect_usage_error_naming(name, [&] { o.validate(); });
  }
}

TEST(Schedule, PaperStepScheduleScaledToTheRun) {
  EXPECT_DOUBLE_EQ(learning_rate(2e-4, 0, 300), 2e-4);
  EXPECT_DOUBLE_EQ(learning_rate(2e-4, 99, 300), 2e-4);
  EXPECT_NEAR(learning_rate(2e-4, 100, 300), 2e-5, 1e-12);
  EXPECT_NEAR(learning_rate(2e-4, 199, 300), 2e-5, 1e-12);
  EXPECT_NEAR(learning_rate(2e-4, 200, 300), 2e-6, 1e-13);
  EXPECT_NEAR(learning_rate(2e-4, 299, 300), 2e-6, 1e-13);
  EXPECT_NEAR(learning_rate(2e-4, 400, 300), 2e-6, 1e-13);  // never a third drop
}

TEST(FeatureStats, MeanAndStdOfTheTrainSplitOnly) {
  data::Dataset ds = synthetic_dataset(2, 1, 6);
  for (auto& p : ds.pairs)
    for (auto& f : p.per_beat) f[0] = p.split == "train" ? 3.0f : 100.0f;
  ds.pairs[0].per_beat[0][1] = 1;
  model::FeatureStats s1, s2;
  compute_feature_stats(ds, s1, s2);
  ASSERT_EQ(s1.mean.size(), 53u);
  EXPECT_FLOAT_EQ(s1.mean[0], 3.0f);        // val pair's 100 is not counted
  EXPECT_GT(s1.std[0], 0.0f);               // constant dimension: floored, not zero
  EXPECT_LT(s1.std[0], 1e-2f);
  s1.validate(53, "stats");
  data::Dataset none = synthetic_dataset(0, 2, 6);
  EXPECT_THROW(compute_feature_stats(none, s1, s2), df::Error);
}

TEST(FrameData, ShiftedWindowsEqualTheModelStagesAtZeroAndShift) {
  std::vector<model::FrameFeatures> fw(200);
  for (std::size_t i = 0; i < fw.size(); ++i)
    for (int d = 0; d < audio::kFrameFeatureDim; ++d) fw[i][d] = std::sin(0.05f * i * (1 + d % 7)) + 0.01f * d;
  const double rate = 22050.0 / 512, dur = 199 / rate;
  const auto ref = model::curve_to_frames_features(fw, rate, dur, 60.0);
  const auto n = static_cast<std::int64_t>(ref.size());
  const auto same = shifted_frame_features(fw, rate, 0.0, n, 60.0);
  ASSERT_EQ(same.size(), ref.size());
  for (std::size_t k = 0; k < ref.size(); ++k)
    for (int d = 0; d < audio::kFrameFeatureDim; ++d) ASSERT_EQ(same[k][d], ref[k][d]) << k << " " << d;
  // Starting 30 frames (0.5 s) later is the same sequence 30 frames on.
  const auto later = shifted_frame_features(fw, rate, 0.5, n - 30, 60.0);
  for (std::size_t k = 0; k + 30 < ref.size(); ++k)
    for (int d = 0; d < audio::kFrameFeatureDim; ++d) ASSERT_NEAR(later[k][d], ref[k + 30][d], 1e-6) << k;
  EXPECT_THROW(shifted_frame_features({}, rate, 0, 3), df::Error);
}

TEST(FrameData, APairGivesItsSongsWindowsAndItsPosesAt60Fps) {
  test::TempDir dir;
  const data::Dataset ds = synthetic_dataset_with_songs(dir.path());
  const auto& p = ds.pairs[0];
  EXPECT_EQ(pair_frame_count(p, 60), 121);  // 2 s at 60 fps, both ends
  const PairFrames fr = pair_frame_data(p, 60);
  ASSERT_EQ(fr.features.size(), 121u);
  ASSERT_EQ(fr.poses.size(), 121u);
  EXPECT_TRUE(test::near(fr.poses[2].root_translation_m, p.motion.frames[1].root_translation_m, 1e-12));
  // The music changes along the pair (clicks), so the windows are not all equal.
  double spread = 0;
  for (const auto& f : fr.features) spread = std::max(spread, std::abs(static_cast<double>(f[39] - fr.features[0][39])));
  EXPECT_GT(spread, 1.0);
  data::PairRecord silent = p;
  silent.audio_path = (dir / "missing.wav").string();
  try {
    pair_frame_data(silent, 60);
    ADD_FAILURE() << "a missing song was accepted";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("missing.wav"), std::string::npos) << e.what();
  }
}

class TrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (bin().empty() || !fs::exists(bin())) GTEST_SKIP() << "DANCEFORMER_BIN not set";
    data_ = dir_ / "tiny.dfdata";
    data::save_dataset(data_, synthetic_dataset());
  }
  // The dance as a motion that spans its beats (a frame on every beat), so that curves fit (the
  // stage-2 key grids' labels).
  fs::path spanning_data() {
    data::Dataset ds = synthetic_dataset();
    for (auto& p : ds.pairs) p.motion.fps = 2;
    const fs::path data = dir_ / "spanning.dfdata";
    data::save_dataset(data, ds);
    return data;
  }
  test::TempDir dir_;
  fs::path data_;
};

TEST_F(TrainCli, TrainsBothStagesAndWritesALoadableModel) {
  auto args = tiny_args(data_, dir_ / "run", 6);
  for (std::size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == "--val-every") args[i + 1] = "3";
  const auto r = test::run_cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("step 6/6"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("steps/s"), std::string::npos);
  EXPECT_NE(r.err.find("ETA"), std::string::npos);
  EXPECT_NE(r.err.find("val step 3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("baselines on val"), std::string::npos) << r.err;
  const std::string log = test::read_text(dir_ / "run" / "train.log");
  EXPECT_NE(log.find("step 6/6"), std::string::npos);
  // Last two checkpoints kept: 4 and 6.
  const auto cks = list_checkpoints(dir_ / "run");
  ASSERT_EQ(cks.size(), 2u);
  EXPECT_EQ(cks[0].filename(), "ckpt-00000006.dfckpt");
  EXPECT_EQ(cks[1].filename(), "ckpt-00000004.dfckpt");
  // The model file loads (model_file.h, what model::Generator reads) with the train split's
  // statistics, and stage 1 generates a val song.
  nn::Model m = nn::load_model_file(dir_ / "run" / "model.dfm");
  EXPECT_EQ(m.config.stats1.mean.size(), 53u);
  // Song-scoped features (the default): the train split's statistics are computed on features
  // already standardised over each song, so every feature but the interval has mean 0 and std
  // about 1 (a pair's own std is 1; the std over pairs of its values can only be that too).
  EXPECT_EQ(m.config.feature_scope, model::FeatureScope::kSong);
  for (const auto* st : {&m.config.stats1, &m.config.stats2})
    for (int k = 0; k < 52; ++k) {
      EXPECT_NEAR(st->mean[static_cast<size_t>(k)], 0.0f, 1e-4f) << k;
      EXPECT_NEAR(st->std[static_cast<size_t>(k)], 1.0f, 1e-3f) << k;
    }
  // The interval is not standardised: its statistic is the raw train vectors' mean.
  double raw52 = 0;
  int n52 = 0;
  for (const auto& p : synthetic_dataset().pairs)
    if (p.split == "train")
      for (const auto& f : p.per_beat) {
        raw52 += f[52];
        ++n52;
      }
  EXPECT_NEAR(m.config.stats1.mean[52], raw52 / n52, 1e-5);
  EXPECT_FALSE(m.has_discriminators());
  const auto g = m.stage1->generate(at::randn({1, 20, 53}), nn::noise_for_seed(3, m.config.stage1.noise_dim));
  EXPECT_EQ(g.size(1), 20);
  EXPECT_TRUE(g.isfinite().all().item<bool>());
  const auto c = load_checkpoint(cks[0]);
  EXPECT_EQ(c.state.step, 6);
}

// --key-grids 2: every train pair (4, each mirrored: 8 dances of 24 beats) also as its two
// every-2nd-beat grids (16 sequences of 12 keys): 8 x (24 - 8) + 16 x (12 - 8) crops of 8.
TEST_F(TrainCli, KeyGridsAddTheEverySecondBeatSequencesToStageOne) {
  auto args = tiny_args(data_, dir_ / "grids", 2);
  args.insert(args.end(), {"--stage", "1", "--key-grids", "2"});
  const auto r = test::run_cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string log = test::read_text(dir_ / "grids" / "train.log");
  EXPECT_NE(log.find("train: 24 train / 1 val pairs, 192 crops"), std::string::npos) << log;
  auto plain = tiny_args(data_, dir_ / "plain", 2);
  plain.insert(plain.end(), {"--stage", "1"});
  ASSERT_EQ(test::run_cli(plain).exit_code, 0);
  EXPECT_NE(test::read_text(dir_ / "plain" / "train.log").find("train: 8 train / 1 val pairs, 128 crops"), std::string::npos);
  // The grids leave the target and feature statistics those of every beat, so that a stage 2
  // trained without them merges (scripts/merge_stages.py compares targets1).
  const nn::Model g = nn::load_model_file(dir_ / "grids" / "model.dfm");
  const nn::Model p = nn::load_model_file(dir_ / "plain" / "model.dfm");
  EXPECT_EQ(g.config.targets1.mean, p.config.targets1.mean);
  EXPECT_EQ(g.config.targets1.std, p.config.targets1.std);
  EXPECT_EQ(g.config.stats1.mean, p.config.stats1.mean);
}

// Stage 2 on the grids too: each grid's segments with their own fitted curves as labels.
TEST_F(TrainCli, KeyGridsAddTheEverySecondBeatSegmentsToStageTwo) {
  const fs::path data = spanning_data();
  auto args = tiny_args(data, dir_ / "grids2", 2);
  args.insert(args.end(), {"--stage", "2", "--key-grids", "2"});
  const auto r = test::run_cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string log = test::read_text(dir_ / "grids2" / "train.log");
  EXPECT_NE(log.find("train: 24 train / 1 val pairs, 192 crops"), std::string::npos) << log;
  EXPECT_NE(log.find("curves fitted"), std::string::npos) << log;
  const nn::Model g = nn::load_model_file(dir_ / "grids2" / "model.dfm");
  EXPECT_TRUE(g.config.has_stage2());
}

// --lambda-offsets with --offsets-coarse-only: the offset loss is measured on the crops of the
// every-2nd-beat grids (here a third of the train crops), so it is above 0 in every logged
// window of a batch of 8; without the flag, on every crop; with weight 0, not at all; and with
// crops longer than any grid (13 beats: the grids have 12 keys) it has no crop to measure.
TEST_F(TrainCli, OffsetLossIsMeasuredOnTheChosenSegments) {
  const fs::path data = spanning_data();
  auto offsets_in_log = [&](const std::string& run, std::vector<std::string> extra, const char* crop = "8") {
    auto args = tiny_args(data, dir_ / run, 4);
    *(std::find(args.begin(), args.end(), "--batch") + 1) = "8";
    *(std::find(args.begin(), args.end(), "--crop") + 1) = crop;
    *(std::find(args.begin(), args.end(), "--log-every") + 1) = "1";
    args.insert(args.end(), {"--stage", "2", "--key-grids", "2"});
    args.insert(args.end(), extra.begin(), extra.end());
    const auto r = test::run_cli(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::vector<double> v;
    std::istringstream log(test::read_text(dir_ / run / "train.log"));
    for (std::string line; std::getline(log, line);) {
      const auto at = line.find("offsets_2 ");
      if (at != std::string::npos) v.push_back(std::stod(line.substr(at + 10)));
    }
    return v;
  };
  const auto coarse = offsets_in_log("coarse", {"--lambda-offsets", "5", "--offsets-coarse-only"});
  const auto all = offsets_in_log("all", {"--lambda-offsets", "5"});
  const auto off = offsets_in_log("off", {"--lambda-offsets", "0"});
  const auto no_grid = offsets_in_log("no_grid", {"--lambda-offsets", "5", "--offsets-coarse-only"}, "12");
  const auto no_grid_all = offsets_in_log("no_grid_all", {"--lambda-offsets", "5"}, "12");
  ASSERT_EQ(no_grid.size(), 4u);
  ASSERT_EQ(no_grid_all.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(no_grid[i], 0) << i;
    EXPECT_GT(no_grid_all[i], 0) << i;
  }
  ASSERT_EQ(coarse.size(), 4u);
  ASSERT_EQ(all.size(), 4u);
  ASSERT_EQ(off.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_GT(coarse[i], 0) << i;
    EXPECT_TRUE(std::isfinite(coarse[i])) << i;
    EXPECT_GT(all[i], 0) << i;
    EXPECT_EQ(off[i], 0) << i;
  }
  // The same crops, the same first step: a loss over a subset of them is another number.
  EXPECT_NE(coarse[0], all[0]);
}

TEST_F(TrainCli, KillNineThenResumeEqualsAnUninterruptedRun) {
  const int steps = 12;
  auto full = tiny_args(data_, dir_ / "full", steps);
  const auto r = test::run_cli(full);
  ASSERT_EQ(r.exit_code, 0) << r.err;

  auto killed = tiny_args(data_, dir_ / "killed", steps);
  killed.insert(killed.end(), {"--throttle-ms", "250"});
  const pid_t pid = spawn_cli(killed, {}, dir_ / "killed_log");
  ASSERT_GT(pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(dir_ / "killed" / "ckpt-00000004.dfckpt") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // a step or two past the checkpoint
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  EXPECT_EQ(wait_exit(pid), 128 + SIGKILL);
  ASSERT_FALSE(fs::exists(dir_ / "killed" / "model.dfm")) << "the run finished before the kill";
  ASSERT_FALSE(list_checkpoints(dir_ / "killed").empty());
  EXPECT_LT(load_checkpoint(list_checkpoints(dir_ / "killed")[0]).state.step, steps);

  auto resume = tiny_args(data_, dir_ / "killed", steps);
  resume.push_back("--resume");
  const auto rr = test::run_cli(resume);
  ASSERT_EQ(rr.exit_code, 0) << rr.err;
  EXPECT_NE(rr.err.find("resumed from"), std::string::npos) << rr.err;
  // Bit-identical: the same weights, buffers, config and statistics.
  EXPECT_TRUE(bytes_of(dir_ / "full" / "model.dfm") == bytes_of(dir_ / "killed" / "model.dfm"));
  EXPECT_TRUE(bytes_of(dir_ / "full" / "ckpt-00000012.dfckpt") == bytes_of(dir_ / "killed" / "ckpt-00000012.dfckpt"));
}

TEST_F(TrainCli, CheckpointCutShortIsRefusedAndThePreviousOneUsed) {
  const auto r = test::run_cli(tiny_args(data_, dir_ / "run", 8));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path reference = dir_ / "reference.dfm";
  fs::copy_file(dir_ / "run" / "model.dfm", reference);
  fs::remove(dir_ / "run" / "model.dfm");
  const fs::path last = dir_ / "run" / "ckpt-00000008.dfckpt";
  const auto size = fs::file_size(last);
  fs::resize_file(last, size / 2);
  try {
    load_checkpoint(last);
    ADD_FAILURE() << "a truncated checkpoint was accepted";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kModel);
    EXPECT_NE(std::string(e.what()).find("ckpt-00000008"), std::string::npos) << e.what();
  }
  // One flipped byte in the middle: the checksum refuses it.
  {
    auto b = bytes_of(dir_ / "run" / "ckpt-00000004.dfckpt");
    b[b.size() / 2] ^= 0x40;
    write_file_atomic(dir_ / "flipped.dfckpt", std::string(b.begin(), b.end()));
    EXPECT_THROW(load_checkpoint(dir_ / "flipped.dfckpt"), df::Error);
  }
  auto resume = tiny_args(data_, dir_ / "run", 8);
  resume.push_back("--resume");
  const auto rr = test::run_cli(resume);
  ASSERT_EQ(rr.exit_code, 0) << rr.err;
  EXPECT_NE(rr.err.find("refused checkpoint"), std::string::npos) << rr.err;
  EXPECT_NE(rr.err.find("at step 4"), std::string::npos) << rr.err;
  EXPECT_TRUE(bytes_of(reference) == bytes_of(dir_ / "run" / "model.dfm"));
}

TEST_F(TrainCli, ResumeSaysWhereTheCheckpointsSettingsDifferFromTheCommandLine) {
  const auto first = test::run_cli(tiny_args(data_, dir_ / "run", 4));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  // The same settings: nothing to say.
  auto same = tiny_args(data_, dir_ / "run", 6);
  same.push_back("--resume");
  const auto rs = test::run_cli(same);
  ASSERT_EQ(rs.exit_code, 0) << rs.err;
  EXPECT_EQ(rs.err.find("settings are kept"), std::string::npos) << rs.err;
  // Another motion weight on the command line: the run keeps the checkpoint's and says so.
  auto other = tiny_args(data_, dir_ / "run", 8);
  other.insert(other.end(), {"--resume", "--lambda-motion", "3"});
  const auto ro = test::run_cli(other);
  ASSERT_EQ(ro.exit_code, 0) << ro.err;
  EXPECT_NE(ro.err.find("the checkpoint's settings are kept where this command line's (flags or defaults) differ: "
                        "lambda_motion 1.0 (here 3.0)"),
            std::string::npos)
      << ro.err;
  EXPECT_NE(test::read_text(dir_ / "run" / "train.log").find("lambda_motion 1.0 (here 3.0)"), std::string::npos);
}

TEST_F(TrainCli, TwoProcessesStayIdenticalAndMatchOneProcess) {
  // Dropout off so that the only difference from one process is BatchNorm's batch statistics
  // (each rank normalises over its own half of the batch) and the summation order.
  model::ModelConfig cfg = model::default_model_config("tiny");
  cfg.stage1.dropout = cfg.stage2.dropout = 0;
  test::write_text(dir_ / "cfg.json", model::to_json_text(cfg));
  const int steps = 6;
  auto args_for = [&](const std::string& out) {
    auto a = tiny_args(data_, dir_ / out, steps);
    a.insert(a.end(), {"--config", (dir_ / "cfg.json").string(), "--dump-params", (dir_ / (out + ".params")).string()});
    return a;
  };
  const auto one = test::run_cli(args_for("one"));
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const std::string port = std::to_string(free_port());
  std::vector<pid_t> pids;
  for (int r = 0; r < 2; ++r)
    pids.push_back(spawn_cli(args_for("two"),
                             {"RANK=" + std::to_string(r), "WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", "MASTER_PORT=" + port},
                             dir_ / ("rank" + std::to_string(r))));
  for (int r = 0; r < 2; ++r) {
    ASSERT_GT(pids[r], 0);
    EXPECT_EQ(wait_exit(pids[r]), 0) << test::read_text(dir_ / ("rank" + std::to_string(r) + ".err"));
  }
  // The ranks hold bit-identical weights and buffers.
  const auto p0 = bytes_of(dir_ / "two.params.rank0"), p1 = bytes_of(dir_ / "two.params.rank1");
  EXPECT_TRUE(p0 == p1);
  EXPECT_TRUE(fs::exists(dir_ / "two" / "ckpt-00000006.dfckpt"));  // rank 0 writes checkpoints
  // Against one process with the same global batch: measured, relative to how far training
  // moved the weights (the initial weights come from a 0-step run with the same seed).
  auto init = tiny_args(data_, dir_ / "init", 1);
  init.insert(init.end(), {"--config", (dir_ / "cfg.json").string(), "--lr", "0"});
  ASSERT_EQ(test::run_cli(init).exit_code, 0);
  const Diff moved = param_diff(dir_ / "one" / "model.dfm", dir_ / "init" / "model.dfm");
  const Diff gap = param_diff(dir_ / "one" / "model.dfm", dir_ / "two" / "model.dfm");
  std::printf("1 vs 2 processes after %d steps: max |dw| %.3g, ||dw|| %.3g; training moved ||w - w0|| %.3g\n",
              steps, gap.max_abs, gap.l2, moved.l2);
  EXPECT_GT(moved.l2, 0);
  // The weights are not the figure to hold them to: Adam normalises every parameter's step, so a
  // parameter whose gradient is near zero moves by about lr either way, whatever the sign noise
  // from BatchNorm's per-rank statistics. The losses are: the two layouts see the same crops
  // with the same weights, so their logged losses (averaged over the ranks) must agree.
  const auto l_one = logged_l2(dir_ / "one" / "train.log"), l_two = logged_l2(dir_ / "two" / "train.log");
  ASSERT_EQ(l_one.size(), static_cast<size_t>(steps / 2));
  ASSERT_EQ(l_two.size(), l_one.size());
  for (size_t i = 0; i < l_one.size(); ++i) {
    std::printf("log line %zu: l2_1 %.5f vs %.5f, l2_2 %.5f vs %.5f\n", i, l_one[i][0], l_two[i][0], l_one[i][1],
                l_two[i][1]);
    for (int s = 0; s < 2; ++s) EXPECT_NEAR(l_two[i][s], l_one[i][s], 0.05 * l_one[i][s]) << "line " << i;  // 5 %
  }
  // And the weights stay of the order of the training movement (no rank trained alone).
  EXPECT_LT(gap.l2, 2.0 * moved.l2);
}

TEST_F(TrainCli, CurveToFramesTrainsOnTheSongsAndItsModelGenerates) {
  const fs::path data = dir_ / "songs.dfdata";
  data::save_dataset(data, synthetic_dataset_with_songs(dir_.path()));
  auto args = tiny_args(data, dir_ / "c2f", 30);
  for (std::size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] == "--val-every") args[i + 1] = "15";
    if (args[i] == "--crop") args[i + 1] = "24";
  }
  // No decoder feedback and no dropout as in the recipe (scripts/train_default.sh); without the
  // motion loss, which trades L2 for motion by design, so that the L2 alone must fall.
  args.insert(args.end(), {"--variant", "curve_to_frames", "--lr", "1e-3", "--no-feedback", "--dropout", "0",
                           "--lambda-motion", "0"});
  const auto r = test::run_cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("curve_to_frames: per-frame music windows of 5 pairs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("crops of 24 frames at 60 fps"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("val step 15"), std::string::npos) << r.err;
  // The L2 on the poses goes down: the mean of the last three progress lines against the first.
  const auto l2 = logged_l2(dir_ / "c2f" / "train.log");
  ASSERT_EQ(l2.size(), 15u);
  const double first = l2.front()[0], last = (l2[12][0] + l2[13][0] + l2[14][0]) / 3;
  std::printf("curve_to_frames l2: first line %.5f, mean of the last three %.5f\n", first, last);
  // A quarter less in 30 steps (the targets are normalised: the L2 starts near the data's
  // variance, 1 per dimension, which the mirrored pairs make harder to fit fast; measured 29 %).
  EXPECT_LT(last, 0.75 * first);
  for (const auto& l : l2) EXPECT_EQ(l[1], 0.0);  // no stage 2
  // The model file loads as a Curve-to-Frames model and generates one finite pose per frame.
  const model::Generator gen(dir_ / "c2f" / "model.dfm");
  EXPECT_EQ(gen.config().kind, model::ModelKind::kCurveToFrames);
  EXPECT_EQ(gen.config().stats1.mean.size(), 52u);
  const data::Dataset ds = data::load_dataset(data);
  const PairFrames fr = pair_frame_data(ds.pairs[4], 60);
  const auto poses = gen.generate_frames(fr.features, 3);
  ASSERT_EQ(poses.size(), fr.features.size());
  for (const auto& p : poses) {
    ASSERT_TRUE(std::isfinite(p.root_translation_m.x) && std::isfinite(p.root_translation_m.y));
    ASSERT_NEAR(motion::norm(p.local_rotations[16]), 1.0, 1e-9);
  }
  // Its checkpoints hold the Curve-to-Frames network (what --resume continues).
  const auto c = load_checkpoint(list_checkpoints(dir_ / "c2f")[0]);
  EXPECT_EQ(c.model.config.kind, model::ModelKind::kCurveToFrames);
  EXPECT_FALSE(static_cast<bool>(c.model.stage2));
}

TEST_F(TrainCli, BadOptionsAreRefusedWithoutOutput) {
  auto a = tiny_args(data_, dir_ / "bad", 4);
  a.insert(a.end(), {"--variant", "curve_to_frames", "--stage", "2"});
  auto r = test::run_cli(a);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("curve_to_frames"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ / "bad" / "model.dfm"));
  // Curve-to-Frames reads the songs: a dataset without them is an input error.
  a = tiny_args(data_, dir_ / "bad", 4);
  a.insert(a.end(), {"--variant", "curve_to_frames"});
  r = test::run_cli(a);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("no audio file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "bad" / "model.dfm"));
  r = test::run_cli(tiny_args(dir_ / "missing.dfdata", dir_ / "bad2", 4));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("missing.dfdata"), std::string::npos);
}

}  // namespace
}  // namespace df::train

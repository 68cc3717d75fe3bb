// Dataset preparation on fixtures in each accepted layout (dwm, PhantomDance, AIST++, BVH),
// bad pairs, the cache (up to date / inputs changed / corrupt), the split, and one real pair.
#include "data/prepare.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <thread>

#include "base/error.h"
#include "base/file.h"
#include "base/log.h"
#include "io/motion_io.h"
#include <mutex>
#include "test_util.h"

using namespace df;
using namespace df::motion;
namespace fs = std::filesystem;
using df::test::write_click_wav;

namespace {


// A motion that steps in time with a beat: the root bobs and the knees bend twice per second.
MotionClip stepping_clip(double fps, double seconds) {
  MotionClip clip;
  clip.fps = fps;
  for (int k = 0; k < static_cast<int>(seconds * fps); ++k) {
    const double t = k / fps;
    Pose p;
    p.root_translation_m = {0.2 * std::sin(0.5 * t), 0.9 + 0.03 * std::cos(4 * M_PI * t), 0.1 * t};
    p.local_rotations[4] = from_axis_angle(Vec3{0.4 + 0.3 * std::sin(2 * M_PI * t), 0, 0});
    p.local_rotations[5] = from_axis_angle(Vec3{0.4 - 0.3 * std::sin(2 * M_PI * t), 0, 0});
    p.local_rotations[16] = from_axis_angle(Vec3{0, 0.2 * std::sin(M_PI * t), -1.0});
    clip.frames.push_back(p);
  }
  return clip;
}

// PhantomDance JSON (../shared/docs/SPECS.md §6.4): Unity world rotations; identity bones, moving root.
void write_phantomdance(const fs::path& path, double seconds) {
  std::string s = "{\"bone_name\": [";
  for (int j = 0; j < kNumJoints; ++j) s += std::string(j ? "," : "") + "\"" + std::string(smpl_skeleton().names[j]) + "\"";
  s += "], \"root_positions\": [";
  const int n = static_cast<int>(seconds * 30);
  for (int k = 0; k < n; ++k) {
    const double t = k / 30.0;
    s += std::string(k ? "," : "") + "[" + std::to_string(0.1 * t) + "," +
         std::to_string(0.9 + 0.05 * std::cos(4 * M_PI * t)) + ",0]";
  }
  s += "], \"rotations\": [";
  for (int k = 0; k < n; ++k) {
    s += k ? ",[" : "[";
    const double a = 0.3 * std::sin(2 * M_PI * k / 30.0);
    for (int j = 0; j < kNumJoints; ++j) {
      // Rotate the whole body a little about y, in time with the beat.
      s += std::string(j ? "," : "") + "[0," + std::to_string(std::sin(a / 2)) + ",0," + std::to_string(std::cos(a / 2)) + "]";
    }
    s += "]";
  }
  test::write_text(path, s + "]}");
}

std::string warnings_during(const std::function<void()>& f) {
  std::string log;
  std::mutex m;
  set_log_callback([&](LogLevel level, const std::string& msg) {
    std::lock_guard<std::mutex> lock(m);
    if (level >= LogLevel::kWarn) log += msg + "\n";
  });
  try {
    f();
  } catch (...) {
    set_log_callback(nullptr);
    throw;
  }
  set_log_callback(nullptr);
  return log;
}

}  // namespace

TEST(prepare_test, bvh_pairs_prepare_and_load_back_identically) {
  test::TempDir tmp;
  fs::create_directories(tmp / "src" / "motions");
  fs::create_directories(tmp / "src" / "music");
  io::write_motion(tmp / "src" / "motions" / "alpha.bvh", stepping_clip(30, 8));
  write_click_wav(tmp / "src" / "music" / "alpha.wav", 9, 0.5);
  io::write_motion(tmp / "src" / "motions" / "lonely.bvh", stepping_clip(30, 2));  // no music
  data::PrepareOptions o;
  o.format = data::SourceFormat::kBvh;
  o.source_dir = tmp / "src";
  o.output = tmp / "out.dfdata";
  o.fit.max_iterations = 20;
  data::PrepareSummary s;
  const std::string warn = warnings_during([&] { s = data::prepare_dataset(o); });
  EXPECT_EQ(s.found, 2);
  EXPECT_EQ(s.kept, 1);
  EXPECT_TRUE(s.rebuilt);
  EXPECT_NE(warn.find("lonely.bvh: no matching music file"), std::string::npos) << warn;
  const data::Dataset ds = data::load_dataset(o.output);
  ASSERT_EQ(ds.pairs.size(), 1u);
  const data::PairRecord& r = ds.pairs[0];
  EXPECT_EQ(r.name, "alpha");
  EXPECT_DOUBLE_EQ(r.time_scale, 1.0);  // no alignment outside dwm by default
  EXPECT_NEAR(r.tempo_bpm, 120, 3);
  ASSERT_GE(r.beat_times_s.size(), 10u);
  EXPECT_EQ(r.per_beat.size(), r.beat_times_s.size());
  EXPECT_EQ(r.per_segment.size(), r.beat_times_s.size() - 1);
  EXPECT_EQ(r.key_poses.size(), r.beat_times_s.size());
  EXPECT_EQ(r.segments.size(), r.beat_times_s.size() - 1);
  EXPECT_EQ(r.motion.num_frames(), 240);
  EXPECT_LT(r.fit_fk_mean_mm, 20);
  // The stored record is exactly what prepare_pair computes.
  const auto pairs = data::discover_pairs(data::SourceFormat::kBvh, tmp / "src");
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_TRUE(data::prepare_pair(pairs[0], o) == r);
}

TEST(prepare_test, phantomdance_and_aist_fixtures_prepare) {
  test::TempDir tmp;
  fs::create_directories(tmp / "pd");
  write_phantomdance(tmp / "pd" / "song1.json", 8);
  write_click_wav(tmp / "pd" / "song1.wav", 8, 0.5, {.rate = 16000});
  data::PrepareOptions o;
  o.format = data::SourceFormat::kPhantomDance;
  o.source_dir = tmp / "pd";
  o.output = tmp / "pd.dfdata";
  o.fit.max_iterations = 10;
  EXPECT_EQ(data::prepare_dataset(o).kept, 1);
  const auto pd = data::load_dataset(o.output);
  EXPECT_DOUBLE_EQ(pd.pairs.at(0).motion.fps, 30.0);
  EXPECT_EQ(pd.header.format, "phantomdance");

  if (!test::have_program("/usr/bin/python3")) GTEST_SKIP() << "needs /usr/bin/python3 for the AIST++ pickle";
  fs::create_directories(tmp / "aist" / "motions");
  fs::create_directories(tmp / "aist" / "wav");
  const auto py = test::run_program(
      {"/usr/bin/python3", "-c",
       "import numpy as np, pickle, sys\n"
       "n = 480\nt = np.arange(n) / 60.0\n"
       "poses = np.zeros((n, 72)); poses[:, 4 * 3] = 0.4 + 0.3 * np.sin(2 * np.pi * t)\n"
       "trans = np.stack([10 * t, 90 + 3 * np.cos(4 * np.pi * t), 0 * t], 1)\n"
       "pickle.dump({'smpl_poses': poses, 'smpl_trans': trans, 'smpl_scaling': np.array([100.0]),"
       " 'smpl_loss': 0.0}, open(sys.argv[1], 'wb'), protocol=4)\n",
       (tmp / "aist" / "motions" / "gBR_sBM_cAll_d04_mBR0_ch01.pkl").string()});
  ASSERT_EQ(py.exit_code, 0) << py.err;
  write_click_wav(tmp / "aist" / "wav" / "mBR0.wav", 9, 0.5);  // paired by the music id
  o.format = data::SourceFormat::kAist;
  o.source_dir = tmp / "aist";
  o.output = tmp / "aist.dfdata";
  EXPECT_EQ(data::prepare_dataset(o).kept, 1);
  const auto aist = data::load_dataset(o.output);
  EXPECT_EQ(aist.pairs.at(0).name, "gBR_sBM_cAll_d04_mBR0_ch01");
  EXPECT_DOUBLE_EQ(aist.pairs.at(0).motion.fps, 60.0);
  EXPECT_GE(aist.pairs.at(0).beat_times_s.size(), 10u);
}

TEST(prepare_test, bad_pairs_are_skipped_with_the_reason) {
  test::TempDir tmp;
  const fs::path src = tmp / "src";
  fs::create_directories(src);
  io::write_motion(src / "good.bvh", stepping_clip(30, 6));
  write_click_wav(src / "good.wav", 7, 0.5);
  io::write_motion(src / "short.bvh", stepping_clip(30, 0.3));  // shorter than two beats
  write_click_wav(src / "short.wav", 7, 0.5);
  io::write_motion(src / "silent.bvh", stepping_clip(30, 6));
  write_click_wav(src / "silent.wav", 7, 0.5, {.silent = true});  // no beats to find
  test::write_text(src / "broken.bvh", "HIERARCHY\nnonsense");
  write_click_wav(src / "broken.wav", 7, 0.5);
  data::PrepareOptions o;
  o.format = data::SourceFormat::kBvh;
  o.source_dir = src;
  o.output = tmp / "out.dfdata";
  o.fit.max_iterations = 10;
  data::PrepareSummary s;
  const std::string warn = warnings_during([&] { s = data::prepare_dataset(o); });
  EXPECT_EQ(s.found, 4);
  EXPECT_EQ(s.kept, 1);
  ASSERT_EQ(s.skipped.size(), 3u);
  std::map<std::string, std::string> why;
  for (const auto& k : s.skipped) why[k.name] = k.reason;
  EXPECT_NE(why["short"].find("shorter than two beats"), std::string::npos) << why["short"];
  EXPECT_NE(why["silent"].find("silent.wav"), std::string::npos) << why["silent"];
  EXPECT_NE(why["broken"].find("broken.bvh"), std::string::npos) << why["broken"];
  EXPECT_NE(warn.find("skipping pair short"), std::string::npos) << warn;
  EXPECT_NE(warn.find("skipping pair silent"), std::string::npos) << warn;

  // Nothing usable at all: an input error, and no output file.
  fs::remove(src / "good.bvh");
  fs::remove(o.output);
  try {
    warnings_during([&] { data::prepare_dataset(o); });
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("no pair could be prepared"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(o.output));
}

// A bad option of the per-pair work (the fitter's iteration limit) is not a bad pair: the run
// stops with its usage error and writes nothing. PrepareOptions::validate refuses it at entry,
// before any pair; the per-pair rethrow of errors other than input errors (prepare_all) has no
// input left that reaches it from outside.
TEST(prepare_test, errors_other_than_bad_input_are_not_skipped) {
  test::TempDir tmp;
  const fs::path src = tmp / "src";
  fs::create_directories(src);
  io::write_motion(src / "good.bvh", stepping_clip(30, 6));
  write_click_wav(src / "good.wav", 7, 0.5);
  data::PrepareOptions o;
  o.format = data::SourceFormat::kBvh;
  o.source_dir = src;
  o.output = tmp / "out.dfdata";
  o.fit.max_iterations = -1;
  try {
    warnings_during([&] { data::prepare_dataset(o); });
    FAIL() << "prepared with max_iterations -1";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage) << e.what();
    EXPECT_NE(std::string(e.what()).find("max_iterations"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.output));
}

TEST(prepare_test, cache_is_reused_rebuilt_on_change_and_on_corruption) {
  test::TempDir tmp;
  const fs::path src = tmp / "src";
  fs::create_directories(src);
  io::write_motion(src / "a.bvh", stepping_clip(30, 5));
  write_click_wav(src / "a.wav", 6, 0.5);
  data::PrepareOptions o;
  o.format = data::SourceFormat::kBvh;
  o.source_dir = src;
  o.output = tmp / "out.dfdata";
  o.fit.max_iterations = 10;
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "missing");
  const auto second = data::prepare_dataset(o);
  EXPECT_FALSE(second.rebuilt);
  EXPECT_EQ(second.cache_state, "up to date");
  EXPECT_EQ(second.kept, 1);
  // An input changed (new mtime and size).
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  write_click_wav(src / "a.wav", 6.5, 0.5);
  const auto third = data::prepare_dataset(o);
  EXPECT_TRUE(third.rebuilt);
  EXPECT_EQ(third.cache_state, "inputs changed");
  // Options are part of the header too.
  o.fit.max_iterations = 11;
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "inputs changed");
  // ... the robust loss and the start points of the fit as well.
  o.fit.huber_k = 3;
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "inputs changed");
  o.fit.two_starts = false;
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "inputs changed");
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "up to date");
  // A flipped byte: detected by the checksum, rebuilt.
  auto bytes = read_file_bytes(o.output);
  bytes[bytes.size() / 2] ^= 1;
  write_file_atomic(o.output, std::string(bytes.begin(), bytes.end()));
  data::PrepareSummary s;
  const std::string warn = warnings_during([&] { s = data::prepare_dataset(o); });
  EXPECT_TRUE(s.rebuilt);
  EXPECT_NE(s.cache_state.find("checksum mismatch"), std::string::npos) << s.cache_state;
  EXPECT_NE(warn.find("rebuilding"), std::string::npos);
  EXPECT_NO_THROW(data::load_dataset(o.output));
}

TEST(prepare_test, split_file_is_honoured_and_validated) {
  test::TempDir tmp;
  const fs::path src = tmp / "src";
  fs::create_directories(src);
  for (const char* n : {"a", "b"}) {
    io::write_motion(src / (std::string(n) + ".bvh"), stepping_clip(30, 4));
    write_click_wav(src / (std::string(n) + ".wav"), 5, 0.5);
  }
  test::write_text(tmp / "split.json", R"({"train": ["a"], "val": ["b"]})");
  data::PrepareOptions o;
  o.format = data::SourceFormat::kBvh;
  o.source_dir = src;
  o.output = tmp / "out.dfdata";
  o.split_file = tmp / "split.json";
  o.fit.max_iterations = 5;
  data::prepare_dataset(o);
  const auto ds = data::load_dataset(o.output);
  ASSERT_EQ(ds.pairs.size(), 2u);
  EXPECT_EQ(ds.pairs[0].split, "train");
  EXPECT_EQ(ds.pairs[1].split, "val");
  EXPECT_NE(ds.header.split_hash, 0u);
  // Changing the split file invalidates the cache.
  test::write_text(tmp / "split.json", R"({"train": ["a", "b"]})");
  EXPECT_EQ(data::prepare_dataset(o).cache_state, "inputs changed");
  EXPECT_EQ(data::load_dataset(o.output).pairs[1].split, "train");
  test::write_text(tmp / "dup.json", R"({"train": ["a"], "val": ["a"]})");
  EXPECT_THROW(data::read_split_file(tmp / "dup.json"), Error);
  test::write_text(tmp / "bad.json", R"({"train": [1]})");
  EXPECT_THROW(data::read_split_file(tmp / "bad.json"), Error);
}

TEST(prepare_test, project_split_covers_the_34_pairs) {
  const fs::path split = test::source_dir() / "data" / "splits" / "dwm_split.json";
  const auto m = data::read_split_file(split);
  EXPECT_EQ(m.size(), 34u);
  int val = 0;
  for (const auto& [name, s] : m) val += s == "val";
  EXPECT_EQ(val, 6);
  DF_REQUIRE_SHARED_DATA("dance_with_melody");
  const auto pairs = data::discover_pairs(data::SourceFormat::kDwm, test::shared_data_dir() / "dance_with_melody");
  ASSERT_EQ(pairs.size(), 34u);
  for (const auto& p : pairs) EXPECT_TRUE(m.count(p.name)) << p.name;
}

TEST(prepare_test, real_dwm_pair_prepares_with_alignment) {
  DF_REQUIRE_SHARED_DATA("dance_with_melody/DANCE_W_24");
  test::TempDir tmp;
  fs::create_directories(tmp / "src");
  fs::create_directory_symlink(test::shared_data_dir() / "dance_with_melody" / "DANCE_W_24", tmp / "src" / "DANCE_W_24");
  fs::create_directories(tmp / "src" / "DANCE_X_9");  // a pair with its files missing
  data::PrepareOptions o;
  o.format = data::SourceFormat::kDwm;
  o.source_dir = tmp / "src";
  o.output = tmp / "dwm.dfdata";
  data::PrepareSummary s;
  const std::string warn = warnings_during([&] { s = data::prepare_dataset(o); });
  EXPECT_EQ(s.kept, 1);
  EXPECT_NE(warn.find("skipping pair DANCE_X_9"), std::string::npos) << warn;
  EXPECT_NE(warn.find("missing file"), std::string::npos) << warn;
  const auto ds = data::load_dataset(o.output);
  const auto& r = ds.pairs.at(0);
  EXPECT_EQ(r.style, "waltz");
  EXPECT_DOUBLE_EQ(r.nominal_start_s, 134 / 25.0);  // config.json start_position
  EXPECT_GE(r.time_scale, 0.97);
  EXPECT_LE(r.time_scale, 1.03);
  EXPECT_NEAR(r.motion.fps, 25.0 / r.time_scale, 1e-12);
  EXPECT_EQ(r.motion.num_frames(), 970);
  EXPECT_GE(r.bc_after, 0);
  EXPECT_GE(r.beat_times_s.size(), 20u);
  EXPECT_GE(r.beat_times_s.front(), 0);
  EXPECT_LE(r.beat_times_s.back(), r.motion.duration_s());
  EXPECT_LT(r.retarget_angle_deg, 5);
}

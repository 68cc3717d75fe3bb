// The dataset file: round trip, checksum, version, truncation.
#include "data/dataset.h"

#include <gtest/gtest.h>

#include <fstream>

#include "base/error.h"
#include "base/file.h"
#include "test_util.h"

using namespace df;

namespace {

data::Dataset sample_dataset() {
  data::Dataset ds;
  ds.header.format = "dwm";
  ds.header.source_dir = "/data/dwm";
  ds.header.options = "align=1";
  ds.header.split_file = "/repo/data/splits/dwm_split.json";
  ds.header.split_hash = 0x1234567890abcdefull;
  ds.header.inputs = {{"/data/dwm/A/audio.mp3", 123, 456789}, {"/data/dwm/A/skeletons.json", 7, -3}};
  for (int i = 0; i < 2; ++i) {
    data::PairRecord p;
    p.name = "PAIR_" + std::to_string(i);
    p.style = "waltz";
    p.split = i ? "val" : "train";
    p.motion_path = "/m";
    p.audio_path = "/a";
    p.nominal_start_s = 1.5;
    p.time_scale = 1.0125;
    p.time_offset_s = -0.04;
    p.motion_start_s = 1.46;
    p.bc_before = 0.1, p.bc_after = 0.2, p.tempo_bpm = 86.13;
    p.beat_times_s = {0.1, 0.8, 1.5};
    audio::StepFeatures f{};
    for (int k = 0; k < audio::kStepFeatureDim; ++k) f[k] = 0.25f * k - i;
    p.per_beat = {f, f, f};
    p.per_segment = {f, f};
    motion::Pose pose;
    pose.root_translation_m = {0.1, 0.9 + i, -0.3};
    pose.local_rotations[5] = motion::from_axis_angle(motion::Vec3{0.1, 0.2, 0.3});
    p.key_poses = {pose, pose, pose};
    std::array<curves::TcbParams, curves::kNumCurves> seg;
    seg.fill(curves::default_params());
    seg[7].tension = 0.5, seg[7].d2 = -0.01;
    p.segments = {seg, seg};
    p.motion.fps = 25 / 1.0125;
    p.motion.frames = {pose, pose, pose, pose};
    p.fit_rotation_mean_deg = 1.2, p.fit_fk_mean_mm = 9.5;
    p.retarget_angle_deg = 0.4, p.retarget_position_mm = 30.1;
    ds.pairs.push_back(p);
  }
  return ds;
}

std::string load_error(const std::filesystem::path& p) {
  try {
    data::load_dataset(p);
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    return e.what();
  }
  ADD_FAILURE() << "loaded a bad file";
  return "";
}

}  // namespace

TEST(dataset_test, round_trip_is_identical) {
  test::TempDir tmp;
  const auto ds = sample_dataset();
  data::save_dataset(tmp / "d.dfdata", ds);
  const auto back = data::load_dataset(tmp / "d.dfdata");
  EXPECT_EQ(back.header, ds.header);
  ASSERT_EQ(back.pairs.size(), 2u);
  EXPECT_TRUE(back.pairs[0] == ds.pairs[0]);
  EXPECT_TRUE(back.pairs[1] == ds.pairs[1]);
  EXPECT_FALSE(back.pairs[0] == ds.pairs[1]);
  EXPECT_EQ(data::load_dataset_header(tmp / "d.dfdata"), ds.header);
  EXPECT_EQ(tmp.files(), std::vector<std::string>{"d.dfdata"});  // no temporary left
}

TEST(dataset_test, corruption_truncation_and_version_are_detected) {
  test::TempDir tmp;
  data::save_dataset(tmp / "d.dfdata", sample_dataset());
  auto bytes = read_file_bytes(tmp / "d.dfdata");
  auto write = [&](const std::string& name, const std::vector<std::uint8_t>& b) {
    write_file_atomic(tmp / name, std::string(b.begin(), b.end()));
    return tmp / name;
  };
  auto flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x40;
  EXPECT_NE(load_error(write("flip.dfdata", flipped)).find("checksum mismatch"), std::string::npos);
  auto cut = bytes;
  cut.resize(cut.size() - 100);
  EXPECT_NE(load_error(write("cut.dfdata", cut)).find("truncated"), std::string::npos);
  auto version = bytes;
  version[8] = 99;
  EXPECT_NE(load_error(write("ver.dfdata", version)).find("version 99"), std::string::npos);
  auto magic = bytes;
  magic[0] = 'X';
  EXPECT_NE(load_error(write("magic.dfdata", magic)).find("not a danceformer dataset"), std::string::npos);
  EXPECT_NE(load_error(tmp / "absent.dfdata").find("absent.dfdata"), std::string::npos);
}

TEST(dataset_test, fnv1a64_reference_values) {
  // ref: FNV test vectors (draft-eastlake-fnv): "" -> cbf29ce484222325, "a" -> af63dc4c8601ec8c.
  EXPECT_EQ(data::fnv1a64("", 0), 0xcbf29ce484222325ull);
  EXPECT_EQ(data::fnv1a64("a", 1), 0xaf63dc4c8601ec8cull);
  EXPECT_EQ(data::fnv1a64("foobar", 6), 0x85944171f73967e8ull);
}

// pipeline::load_model_and_song: the model beside the decoding, its errors first.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "base/error.h"
#include "pipeline/pipeline.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using df::pipeline::load_model_and_song;

const fs::path& song() {
  static const fs::path p = df::test::source_dir() / "samples" / "sectoid_metal_madness_excerpt.ogg";
  return p;
}
const fs::path& model() {
  static const fs::path p = df::test::source_dir() / "models" / "danceformer-default.dfm";
  return p;
}

TEST(LoadModelAndSong, GivesTheModelTheSideInputsAndTheSong) {
  const df::pipeline::Options o;
  const auto in = load_model_and_song([] { return std::make_shared<const df::model::Generator>(model()); }, model(),
                                      song(), o);
  ASSERT_TRUE(in.gen);
  EXPECT_TRUE(in.gen->config().has_stage2());
  EXPECT_NEAR(in.audio.duration_s, 30.0, 0.1);
  EXPECT_GT(in.model_s, 0);
  EXPECT_GT(in.decode_s, 0);
}

TEST(LoadModelAndSong, TheModelsErrorComesFirst) {
  const df::pipeline::Options o;
  // A model that fails after a while: its error, not the song's, although the song is missing.
  try {
    load_model_and_song(
        []() -> std::shared_ptr<const df::model::Generator> {
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          throw df::model_error("m.dfm: checksum mismatch (the file is corrupted)");
        },
        model(), "/nonexistent/song.ogg", o);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kModel);
    EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
  }
  // A model that fails at once beside a good song: the model's error (the decoding, told to stop,
  // gives none of its own).
  try {
    load_model_and_song(
        []() -> std::shared_ptr<const df::model::Generator> { throw df::model_error("m.dfm: file not found"); },
        model(), song(), o);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kModel);
  }
  // A missing beats file: its error after the model's, before the song's.
  df::pipeline::Options with_beats;
  with_beats.beats_file = "/nonexistent/beats.txt";
  try {
    load_model_and_song(
        []() -> std::shared_ptr<const df::model::Generator> { throw df::model_error("m.dfm: file not found"); },
        model(), "/nonexistent/song.ogg", with_beats);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kModel) << e.what();
  }
  try {
    load_model_and_song([] { return std::make_shared<const df::model::Generator>(model()); }, model(),
                        "/nonexistent/song.ogg", with_beats);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/beats.txt"), std::string::npos) << e.what();
  }
  // A loader that gives no model: an internal error, not a crash.
  EXPECT_THROW(load_model_and_song([] { return std::shared_ptr<const df::model::Generator>(); }, model(), song(), o),
               df::Error);
  // A good model and a missing song: the song's error.
  try {
    load_model_and_song([] { return std::make_shared<const df::model::Generator>(model()); }, model(),
                        "/nonexistent/song.ogg", o);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/song.ogg"), std::string::npos) << e.what();
  }
}

}  // namespace

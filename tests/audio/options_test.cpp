// validate() of the audio stage's options: each bad field is a usage error that names it, at the
// entry of the function that takes the options.
#include <gtest/gtest.h>

#include <vector>

#include "audio/beats.h"
#include "audio/onset.h"
#include "options_checks.h"

namespace {

using df::audio::BeatOptions;
using df::audio::OnsetOptions;
using df::audio::TempoOptions;
using df::test::expect_usage_error_naming;

TEST(AudioOptions, BeatOptionsNameTheBadField) {
  EXPECT_NO_THROW(BeatOptions{}.validate());
  EXPECT_NO_THROW(BeatOptions::librosa().validate());
  const std::vector<float> onset(400, 1.0f);
  auto bad = [&](auto set, const char* field) {
    BeatOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::audio::beat_track_onset(onset, 22050, 512, o); });
  };
  bad([](BeatOptions& o) { o.bpm = 0.0; }, "--bpm");
  bad([](BeatOptions& o) { o.bpm = 2000.0; }, "--bpm");
  bad([](BeatOptions& o) { o.start_bpm = -1; }, "start_bpm");
  bad([](BeatOptions& o) { o.tightness = -5; }, "tightness");
  bad([](BeatOptions& o) { o.min_section_s = 0; }, "min_section_s");
}

TEST(AudioOptions, OnsetAndTempoOptionsNameTheBadField) {
  EXPECT_NO_THROW(OnsetOptions{}.validate());
  EXPECT_NO_THROW(TempoOptions{}.validate());
  const std::vector<float> db(4 * 8, 0.0f);
  auto bad_onset = [&](auto set, const char* field) {
    OnsetOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::audio::onset_strength_from_db(db.data(), 4, 8, o); });
  };
  bad_onset([](OnsetOptions& o) { o.lag = 0; }, "lag");
  bad_onset([](OnsetOptions& o) { o.n_fft = 1; }, "n_fft");
  bad_onset([](OnsetOptions& o) { o.hop = 0; }, "hop");
  bad_onset([](OnsetOptions& o) { o.bands_used = -1; }, "bands_used");
  const std::vector<float> onset(400, 1.0f);
  auto bad_tempo = [&](auto set, const char* field) {
    TempoOptions o;
    set(o);
    expect_usage_error_naming(field, [&] { df::audio::estimate_tempo(onset, 22050, 512, o); });
  };
  bad_tempo([](TempoOptions& o) { o.start_bpm = 0; }, "start_bpm");
  bad_tempo([](TempoOptions& o) { o.std_bpm = -1; }, "std_bpm");
  bad_tempo([](TempoOptions& o) { o.ac_size_s = 0; }, "ac_size_s");
}

}  // namespace

// The mir_eval.beat port against mir_eval's own regression fixtures (every value to 1e-6).
#include "eval/beat_metrics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "audio/audio.h"
#include "audio/beats.h"
#include "base/error.h"
#include "test_util.h"

namespace df::eval {
namespace {

std::vector<double> load_events(const std::filesystem::path& p) {
  // ref: mir_eval.io.load_events: first column, '#' comments skipped
  std::ifstream in(p);
  EXPECT_TRUE(in) << p;
  std::vector<double> v;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    double t;
    if (ls >> t) v.push_back(t);
  }
  return v;
}

TEST(BeatMetrics, MatchesEveryMirEvalFixture) {
  DF_REQUIRE_SHARED_DATA("beats/mir_eval/beat");
  const auto dir = test::shared_data_dir() / "beats/mir_eval/beat";
  int files = 0, values = 0;
  double max_dev = 0;
  for (int i = 0; i < 10; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%02d", i);
    const auto ref = load_events(dir / ("ref" + std::string(name) + ".txt"));
    const auto est = load_events(dir / ("est" + std::string(name) + ".txt"));
    std::ifstream jf(dir / ("output" + std::string(name) + ".json"));
    ASSERT_TRUE(jf);
    const nlohmann::json expected = nlohmann::json::parse(jf);
    const BeatScores s = evaluate_beats(ref, est);
    for (const auto& [key, value] : s.named()) {
      ASSERT_TRUE(expected.contains(key)) << key;
      EXPECT_NEAR(value, expected[key].get<double>(), 1e-6) << "fixture " << name << " metric " << key;
      max_dev = std::max(max_dev, std::abs(value - expected[key].get<double>()));
      ++values;
    }
    EXPECT_EQ(expected.size(), s.named().size()) << name;
    ++files;
  }
  EXPECT_EQ(files, 10);
  EXPECT_EQ(values, 100);
  char dev[32];
  std::snprintf(dev, sizeof dev, "%.3g", max_dev);
  RecordProperty("max_abs_deviation", dev);
}

TEST(BeatMetrics, PerfectAndShiftedSequences) {
  std::vector<double> ref;
  for (int i = 0; i < 100; ++i) ref.push_back(5.0 + 0.5 * i);
  const BeatScores same = evaluate_beats(ref, ref);
  EXPECT_DOUBLE_EQ(same.f_measure, 1.0);
  EXPECT_DOUBLE_EQ(same.cmlt, 1.0);
  EXPECT_DOUBLE_EQ(same.amlt, 1.0);
  EXPECT_DOUBLE_EQ(same.goto_score, 1.0);
  EXPECT_NEAR(same.cemgil, 1.0, 1e-12);
  // Off-beat (half a period late): F = 0, CMLt = 0, but AMLt = 1 (the off-beat variation).
  std::vector<double> off;
  for (double t : ref) off.push_back(t + 0.25);
  const BeatScores o = evaluate_beats(ref, off);
  EXPECT_DOUBLE_EQ(o.f_measure, 0.0);
  EXPECT_DOUBLE_EQ(o.cmlt, 0.0);
  EXPECT_GT(o.amlt, 0.95);
  // Within the 70 ms window counts; beyond it does not.
  std::vector<double> late60, late80;
  for (double t : ref) {
    late60.push_back(t + 0.06);
    late80.push_back(t + 0.08);
  }
  EXPECT_DOUBLE_EQ(f_measure(ref, late60), 1.0);
  EXPECT_DOUBLE_EQ(f_measure(ref, late80), 0.0);
}

TEST(BeatMetrics, EmptyAndShortInputsScoreZero) {
  const std::vector<double> ref = {6.0, 6.5, 7.0, 7.5};
  const BeatScores e = evaluate_beats(ref, {});
  for (const auto& [k, v] : e.named()) EXPECT_EQ(v, 0.0) << k;
  const BeatScores one = evaluate_beats(ref, {6.0});
  EXPECT_GT(one.f_measure, 0.0);
  EXPECT_EQ(one.p_score, 0.0);
  EXPECT_EQ(one.cmlt, 0.0);
  EXPECT_EQ(one.information_gain, 0.0);
  // Everything before 5 s is trimmed by default.
  const BeatScores early = evaluate_beats({1, 2, 3}, {1, 2, 3});
  EXPECT_EQ(early.f_measure, 0.0);
  EXPECT_EQ(evaluate_beats({1, 2, 3}, {1, 2, 3}, 0.0).f_measure, 1.0);
}

TEST(BeatMetrics, RejectsInvalidTimes) {
  EXPECT_THROW(evaluate_beats({6, 5}, {6}), df::Error);
  EXPECT_THROW(evaluate_beats({6, 40000}, {6}), df::Error);
  EXPECT_THROW(evaluate_beats({6, std::nan("")}, {6}), df::Error);
}

// The beat tracker (librosa 0.10.2 DP) against the beats of Ellis' MATLAB tracker on
// test2_8000.wav (librosa_matlab_ref; a tolerance reference: F-measure >= 0.95, untrimmed).
std::vector<double> matlab_beats() {
  return load_events(test::shared_data_dir() / "beats/librosa_matlab_ref/beat-beat-000.beats.txt");
}

TEST(BeatTrackerReference, FromTheReferenceOnsetEnvelope) {
  DF_REQUIRE_SHARED_DATA("beats/librosa_matlab_ref");
  const auto env_d = load_events(test::shared_data_dir() / "beats/librosa_matlab_ref/beat-beat-000.onsetenv.txt");
  const std::vector<float> env(env_d.begin(), env_d.end());
  // ref: librosa tests test_beat: beat_track(onset_envelope=onsetenv, sr=8000, hop_length=32)
  //   with librosa's settings, and with ours (tightness 400, fractional tempo).
  const auto ref = matlab_beats();
  ASSERT_EQ(ref.size(), 56u);
  const audio::BeatResult lib = audio::beat_track_onset(env, 8000.0, 32, audio::BeatOptions::librosa());
  const double f_lib = f_measure(ref, lib.beat_times_s);
  EXPECT_GE(f_lib, 0.95) << "tempo " << lib.tempo_bpm << ", " << lib.beat_times_s.size() << " beats";
  const audio::BeatResult r = audio::beat_track_onset(env, 8000.0, 32);
  const double f = f_measure(ref, r.beat_times_s);
  EXPECT_GE(f, 0.95) << "tempo " << r.tempo_bpm << ", " << r.beat_times_s.size() << " beats";
  RecordProperty("f_measure_librosa", std::to_string(f_lib));
  RecordProperty("f_measure", std::to_string(f));
  RecordProperty("tempo_bpm", std::to_string(r.tempo_bpm));
}

TEST(BeatTrackerReference, FromTheTest2Audio) {
  DF_REQUIRE_SHARED_DATA("beats/librosa_matlab_ref");
  // The whole pipeline on the audio (8 kHz resampled to 22.05 kHz, 2048 / 512 STFT, 128-band
  // median onset envelope), scored over the whole file (no 5 s trim): the F >= 0.95.
  const audio::Audio a = audio::load_audio(test::shared_data_dir() / "beats/librosa_matlab_ref/test2_8000.wav");
  const audio::BeatResult r = audio::track_beats(a);
  const BeatScores s = evaluate_beats(matlab_beats(), r.beat_times_s, 0.0);
  EXPECT_GE(s.f_measure, 0.95) << "tempo " << r.tempo_bpm << ", " << r.beat_times_s.size() << " beats";
  EXPECT_GE(s.cmlt, 0.95);
  RecordProperty("f_measure", std::to_string(s.f_measure));
  RecordProperty("cmlt", std::to_string(s.cmlt));
  RecordProperty("tempo_bpm", std::to_string(r.tempo_bpm));
}

TEST(BeatTrackerReference, LibrosaExactIsLateOnTest2Audio) {
  DF_REQUIRE_SHARED_DATA("beats/librosa_matlab_ref");
  // librosa 0.10.2's own settings (BeatOptions::librosa()): the same beats, but its centred
  // onset envelope puts each onset 2 frames (46 ms) late, so the beats sit ~65 ms after the
  // MATLAB tracker's, near the 70 ms window: F ~0.74 while the continuity metrics (tolerance
  // relative to the period) stay ~0.98. This is the latency the default compensates (docs/AUDIO.md).
  const audio::Audio a = audio::load_audio(test::shared_data_dir() / "beats/librosa_matlab_ref/test2_8000.wav");
  const audio::BeatResult lib = audio::track_beats(a, audio::BeatOptions::librosa());
  const BeatScores s = evaluate_beats(matlab_beats(), lib.beat_times_s, 0.0);
  EXPECT_LT(s.f_measure, 0.85);
  EXPECT_GE(s.cmlt, 0.95);
  std::vector<double> late;
  for (std::size_t i = 0, j = 0; i < lib.beat_times_s.size(); ++i) {
    const auto ref = matlab_beats();
    while (j + 1 < ref.size() && std::abs(ref[j + 1] - lib.beat_times_s[i]) < std::abs(ref[j] - lib.beat_times_s[i])) ++j;
    late.push_back(lib.beat_times_s[i] - ref[j]);
  }
  std::sort(late.begin(), late.end());
  const double median_late = late[late.size() / 2];
  EXPECT_GT(median_late, 0.045);
  EXPECT_LT(median_late, 0.085);
  // ... and the default is not late: its median offset is within one frame (23 ms).
  const audio::BeatResult ours = audio::track_beats(a);
  std::vector<double> d;
  const auto ref = matlab_beats();
  for (double t : ours.beat_times_s) {
    double best = 1e9;
    for (double q : ref) if (std::abs(t - q) < std::abs(best)) best = t - q;
    d.push_back(best);
  }
  std::sort(d.begin(), d.end());
  EXPECT_LT(std::abs(d[d.size() / 2]), 0.0233);
  RecordProperty("librosa_median_offset_s", std::to_string(median_late));
  RecordProperty("default_median_offset_s", std::to_string(d[d.size() / 2]));
}

}  // namespace
}  // namespace df::eval

// The tracker on synthetic music: click tracks at known tempi, silence, short audio, the --bpm
// override, and the beat-file reader.
#include <gtest/gtest.h>

#include <cmath>

#include "audio/audio.h"
#include "audio/beats.h"
#include "audio/onset.h"
#include "base/error.h"
#include "test_util.h"
#include "wav_writer.h"

namespace df::audio {
namespace {

Audio make_audio(std::vector<float> y, const std::string& name = "synthetic.wav") {
  Audio a;
  a.sample_rate_hz = 22050;
  a.duration_s = static_cast<double>(y.size()) / 22050;
  a.samples = std::move(y);
  a.source = name;
  return a;
}

// Fraction of clicks with a beat within 50 ms.
double hit_rate(const std::vector<double>& clicks, const std::vector<double>& beats) {
  int hits = 0;
  for (double c : clicks) {
    for (double b : beats) {
      if (std::abs(b - c) <= 0.05) {
        ++hits;
        break;
      }
    }
  }
  return static_cast<double>(hits) / clicks.size();
}

TEST(Beats, ClickTracksAtSeveralTempi) {
  for (double bpm : {90.0, 120.0, 150.0}) {
    const auto clicks = test::grid(0.5, 60.0 / bpm, 29.5);
    const Audio a = make_audio(test::click_track(30.0, 22050, clicks));
    const BeatResult r = track_beats(a);
    // the tempo is quantised to 60 * 22050 / (512 k)
    EXPECT_NEAR(r.tempo_bpm, bpm, 0.035 * bpm) << bpm;
    EXPECT_GT(hit_rate(clicks, r.beat_times_s), 0.9) << bpm;
    EXPECT_TRUE(std::is_sorted(r.beat_times_s.begin(), r.beat_times_s.end()));
    EXPECT_GE(r.beat_times_s.size(), clicks.size() - 6);
    // librosa 0.10.2 trims frames from each end whose local score is at or below the threshold
    // (about the beats' RMS local score), so weaker clicks at the very ends may go; the rest stay.
    EXPECT_GT(r.beat_times_s.back(), clicks.back() - 3 * 60.0 / bpm);
    EXPECT_LT(r.beat_times_s.front(), clicks.front() + 3 * 60.0 / bpm);
  }
}

TEST(Beats, TempoIsNotQuantisedToWholeFrames) {
  // 170 BPM is 15.2 frames per beat at 22050 / 512: librosa's whole-lag tempo reads 172.27
  // (2584 / 15) and its DP drifts; the refined tempo and fractional period stay on the clicks.
  const auto clicks = test::grid(0.5, 60.0 / 170, 59.5);
  const Audio a = make_audio(test::click_track(60.0, 22050, clicks));
  const BeatResult lib = track_beats(a, BeatOptions::librosa());
  EXPECT_NEAR(lib.tempo_bpm, 60.0 * 22050 / (512 * 15), 1e-9);
  const BeatResult r = track_beats(a);
  EXPECT_NEAR(r.tempo_bpm, 170.0, 0.01 * 170);  // parabolic interpolation of a peaky autocorrelation: 171.1
  EXPECT_GT(hit_rate(clicks, r.beat_times_s), 0.97);
  // and the fractional period in the DP itself: at the given exact tempo every click is hit
  BeatOptions o;
  o.bpm = 170.0;
  EXPECT_GT(hit_rate(clicks, track_beats(a, o).beat_times_s), 0.97);
}

TEST(Beats, LatencyCompensationMovesBeatsTwoFramesEarlier) {
  const auto clicks = test::grid(0.5, 0.5, 29.5);
  const Audio a = make_audio(test::click_track(30.0, 22050, clicks));
  BeatOptions late;
  late.compensate_latency = false;
  const BeatResult r0 = track_beats(a, late), r1 = track_beats(a);
  ASSERT_FALSE(r1.beat_times_s.empty());
  // the same beats, 2 frames (2 * 512 / 22050 = 46.4 ms) apart
  int matched = 0;
  for (double t : r1.beat_times_s) {
    for (double u : r0.beat_times_s) {
      if (std::abs((u - t) - 2 * 512.0 / 22050) < 1e-9) {
        ++matched;
        break;
      }
    }
  }
  EXPECT_GE(matched, static_cast<int>(r1.beat_times_s.size()) - 2);
}

TEST(Beats, BpmOverrideSteersTheTracker) {
  const auto clicks = test::grid(0.5, 0.5, 19.5);  // 120 BPM
  const Audio a = make_audio(test::click_track(20.0, 22050, clicks));
  BeatOptions o;
  o.bpm = 60.0;  // half tempo: every other click
  const BeatResult r = track_beats(a, o);
  EXPECT_EQ(r.tempo_bpm, 60.0);
  ASSERT_GT(r.beat_times_s.size(), 10u);
  for (std::size_t i = 1; i < r.beat_times_s.size(); ++i) EXPECT_NEAR(r.beat_times_s[i] - r.beat_times_s[i - 1], 1.0, 0.06);
  o.bpm = -3;
  EXPECT_THROW(track_beats(a, o), df::Error);
}

TEST(Beats, SilenceIsAClearErrorOrAGridWithBpm) {
  const Audio a = make_audio(std::vector<float>(22050 * 5, 0.0f), "silence.wav");
  try {
    track_beats(a);
    ADD_FAILURE() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    EXPECT_NE(std::string(e.what()).find("silence.wav"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("silent"), std::string::npos) << e.what();
  }
  BeatOptions o;
  o.bpm = 120;
  const BeatResult g = track_beats(a, o);
  ASSERT_EQ(g.beat_times_s.size(), 10u);  // 0, 0.5, ..., 4.5
  EXPECT_DOUBLE_EQ(g.beat_times_s[3], 1.5);
}

TEST(Beats, ShortAudioWorksOrFailsClearly) {
  for (double seconds : {0.01, 0.3, 1.0}) {
    const Audio a = make_audio(test::click_track(seconds, 22050, {0.05, 0.15}), "short.wav");
    try {
      const BeatResult r = track_beats(a);
      EXPECT_FALSE(r.beat_times_s.empty());
      for (double t : r.beat_times_s) EXPECT_LE(t, seconds + 0.05);
      EXPECT_GE(seconds, 1.0) << "under 1 s must be an error";
    } catch (const df::Error& e) {
      EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
      EXPECT_NE(std::string(e.what()).find("short.wav"), std::string::npos) << e.what();
      if (seconds < 1.0) {
        EXPECT_NE(std::string(e.what()).find("too short"), std::string::npos) << e.what();
      }
    }
  }
  // with --bpm, short audio gets beats (no crash, times inside the audio)
  BeatOptions o;
  o.bpm = 120;
  const Audio a = make_audio(test::click_track(0.3, 22050, {0.05, 0.15}), "short.wav");
  try {
    for (double t : track_beats(a, o).beat_times_s) EXPECT_LE(t, 0.35);
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput) << e.what();
  }
}

TEST(Beats, DegenerateEnvelopesGiveNoBeats) {
  EXPECT_TRUE(beat_track_frames({}, 43.07, 120).empty());
  EXPECT_TRUE(beat_track_frames({0, 0, 0, 0}, 43.07, 120).empty());
  EXPECT_TRUE(beat_track_frames({1.0f}, 43.07, 120).empty());
  // a constant envelope: no local maximum of the cumulative score
  EXPECT_NO_THROW(beat_track_frames(std::vector<float>(500, 1.0f), 43.07, 120));
  EXPECT_TRUE(beat_track_onset(std::vector<float>(100, 0.0f), 22050, 512).beat_times_s.empty());
  EXPECT_EQ(estimate_tempo({}, 22050, 512), 0.0);
}

TEST(Beats, ReadBeatFile) {
  test::TempDir dir;
  test::write_text(dir / "b.txt", "# comment\n0.5\t1\n\n1.0 2\n1.5,3\n");
  EXPECT_EQ(read_beat_file(dir / "b.txt"), (std::vector<double>{0.5, 1.0, 1.5}));
  test::write_text(dir / "bad.txt", "0.5\nabc\n");
  EXPECT_THROW(read_beat_file(dir / "bad.txt"), df::Error);
  test::write_text(dir / "dec.txt", "0.5\n0.4\n");
  try {
    read_beat_file(dir / "dec.txt");
    ADD_FAILURE();
  } catch (const df::Error& e) {
    EXPECT_NE(std::string(e.what()).find("dec.txt:2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_beat_file(dir / "missing.txt"), df::Error);
}

}  // namespace
}  // namespace df::audio

namespace df::audio {
namespace {

// The times of t in [lo, hi).
std::vector<double> within(const std::vector<double>& t, double lo, double hi) {
  std::vector<double> out;
  for (double x : t) if (x >= lo && x < hi) out.push_back(x);
  return out;
}

// Clicks at `slow_bpm` from 0.5 s until change_s - 0.1, then at `fast_bpm` from fast_from_s
// until end_s - 0.5, as a 22 050 Hz song.
struct TwoTempi {
  std::vector<double> slow, fast, clicks;
  Audio audio;
};
TwoTempi two_tempi(double slow_bpm, double change_s, double fast_from_s, double fast_bpm, double end_s,
                   const std::string& name) {
  TwoTempi t;
  t.slow = test::grid(0.5, 60.0 / slow_bpm, change_s - 0.1);
  t.fast = test::grid(fast_from_s, 60.0 / fast_bpm, end_s - 0.5);
  t.clicks = t.slow;
  t.clicks.insert(t.clicks.end(), t.fast.begin(), t.fast.end());
  t.audio = make_audio(test::click_track(end_s, 22050, t.clicks), name);
  return t;
}

// A song at 95 BPM, then at 171 BPM. One tempo for the whole file puts the beats of
// one half off its clicks; the sections follow the change (docs/AUDIO.md "Tempo changes").
TEST(Beats, TheGridFollowsATempoChange) {
  const double change_s = 40.0, end_s = 80.0;
  const TwoTempi c = two_tempi(95, change_s, change_s, 171, end_s, "two_tempi.wav");
  const BeatResult r = track_beats(c.audio);
  ASSERT_EQ(r.sections.size(), 2u) << "tempo " << r.tempo_bpm;
  EXPECT_NEAR(r.sections[0].bpm, 95, 95 * 0.02);
  EXPECT_NEAR(r.sections[1].bpm, 171, 171 * 0.02);
  EXPECT_NEAR(r.sections[1].start_s, change_s, 4.0);
  EXPECT_DOUBLE_EQ(r.tempo_bpm, r.sections[0].bpm);
  // Each half: its clicks found (recall) and its beats on clicks (precision).
  const auto b1 = within(r.beat_times_s, 0, change_s - 1), b2 = within(r.beat_times_s, change_s + 1, end_s);
  EXPECT_GT(hit_rate(c.slow, r.beat_times_s), 0.9);
  EXPECT_GT(hit_rate(c.fast, r.beat_times_s), 0.9);
  EXPECT_GT(hit_rate(b1, c.clicks), 0.9);
  EXPECT_GT(hit_rate(b2, c.clicks), 0.9);
  // librosa's one tempo: the beats of one half are not on its clicks (or not one per click).
  const BeatResult one = track_beats(c.audio, BeatOptions::librosa());
  EXPECT_TRUE(one.sections.empty());
  const auto o1 = within(one.beat_times_s, 0, change_s - 1), o2 = within(one.beat_times_s, change_s + 1, end_s);
  EXPECT_LT(std::min(hit_rate(o1, c.clicks), hit_rate(o2, c.clicks)), 0.8)
      << one.tempo_bpm << " BPM: " << o1.size() << " and " << o2.size() << " beats";
}

// 135 BPM then 170.7 BPM (a ratio of 1.26, near 5:4 but not a metrical relative): the two
// Frets-on-Fire tempi of escape_from_chaosland and chaos_god, 30 s each, the first fast click
// one slow beat after the last slow one. Every click of both halves gets a beat within 50 ms,
// and the beats are on clicks.
TEST(Beats, TheGridFollowsANearRatioTempoChange) {
  const double change_s = 30.0, end_s = 60.0;
  const double last_slow_s = test::grid(0.5, 60.0 / 135, change_s - 0.1).back();
  const TwoTempi c = two_tempi(135, change_s, last_slow_s + 60.0 / 135, 170.7, end_s, "135_then_170.wav");
  const BeatResult r = track_beats(c.audio);
  ASSERT_EQ(r.sections.size(), 2u) << "tempo " << r.tempo_bpm;
  EXPECT_NEAR(r.sections[0].bpm, 135, 135 * 0.02);
  EXPECT_NEAR(r.sections[1].bpm, 170.7, 170.7 * 0.02);
  EXPECT_NEAR(r.sections[1].start_s, change_s, 4.0);
  // The tracker's trim may drop a weak click or two at the very ends (ClickTracksAtSeveralTempi).
  EXPECT_EQ(hit_rate(within(c.slow, 2.0, change_s), r.beat_times_s), 1.0);
  EXPECT_EQ(hit_rate(within(c.fast, change_s, end_s - 2.0), r.beat_times_s), 1.0);
  EXPECT_GT(hit_rate(r.beat_times_s, c.clicks), 0.95);
}

TEST(Beats, ASteadyTempoIsOneSection) {
  const auto clicks = test::grid(0.5, 60.0 / 128, 59.5);
  const Audio a = make_audio(test::click_track(60.0, 22050, clicks));
  EXPECT_TRUE(track_beats(a).sections.empty());
  // Half-time and 3:2 stretches are the same tempo read another way, not a change.
  EXPECT_EQ(tempo_sections(std::vector<float>(2584 * 60 / 60, 0.0f), 22050, 512, 128).size(), 1u);
}

}  // namespace
}  // namespace df::audio

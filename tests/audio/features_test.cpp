// The 52-d framewise and 53-d step features: layout, values on known signals, window maths.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "audio/features.h"
#include "base/error.h"
#include "wav_writer.h"

namespace df::audio {
namespace {

Audio make_audio(std::vector<float> y) {
  Audio a;
  a.sample_rate_hz = 22050;
  a.duration_s = static_cast<double>(y.size()) / 22050;
  a.samples = std::move(y);
  a.source = "synthetic.wav";
  return a;
}

std::vector<float> tone(double seconds, double hz, double amp = 0.3) {
  std::vector<float> y(static_cast<std::size_t>(seconds * 22050));
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = static_cast<float>(amp * std::sin(2 * std::numbers::pi * hz * i / 22050));
  return y;
}

TEST(Features, ChromaAndTuningOfATone) {
  // 25 cents sharp of A4: chroma peaks at A (index 9 from C), tuning ~0.25
  const Audio a = make_audio(tone(4.0, 440.0 * std::pow(2.0, 0.25 / 12)));
  const FrameAnalysis fa = analyze_frames(a, false, true);
  const FrameFeatures& ff = fa.features;
  // piptrack's parabolic interpolation on the Hann power spectrum is biased toward the bin:
  // 0.22 here (librosa's estimator, not exact for a single partial)
  EXPECT_NEAR(ff.tuning, 0.25, 0.05);
  ASSERT_EQ(ff.frames, 1 + a.samples.size() / 512);
  const float* mid = ff.frame(ff.frames / 2);
  for (int c = 0; c < 12; ++c) {
    if (c == 9) EXPECT_FLOAT_EQ(mid[kChromaOffset + c], 1.0f);
    else EXPECT_LT(mid[kChromaOffset + c], 0.5f) << c;
  }
  // energy of a 0.3-amplitude sine through the Hann window: sum (w x)^2 = 2048 * 0.375 * 0.045
  EXPECT_NEAR(mid[kEnergyIndex], 10 * std::log10(2048 * 0.375 * 0.045), 0.1);
  // steady tone: deltas ~0 in the middle
  for (int k = 0; k < kMfccCount; ++k) EXPECT_NEAR(mid[kMfccCount + k], 0.0, 1e-3);
}

// The frames are analysed by up to kMaxAnalysisThreads workers over contiguous ranges: any number
// gives the same values, tuning and onset envelope (a chord with accents every 0.5 s, 25 s =
// 1 077 frames: enough for 4 workers of at least 256).
TEST(Features, AnyNumberOfWorkersGivesTheSameAnalysis) {
  std::vector<float> y = tone(25.0, 440.0 * std::pow(2.0, 0.1 / 12), 0.2);
  const std::vector<float> fifth = tone(25.0, 660.0, 0.1);
  for (std::size_t i = 0; i < y.size(); ++i) y[i] += fifth[i] * (i % 11025 < 2000 ? 1.0f : 0.2f);
  const Audio a = make_audio(y);
  const FrameAnalysis one = analyze_frames(a, true, true, true, 1);
  ASSERT_GE(one.features.frames, 4u * 256);
  for (int w : {2, 3, 4}) {
    const FrameAnalysis many = analyze_frames(a, true, true, true, w);
    EXPECT_EQ(many.features.values, one.features.values) << w;
    EXPECT_EQ(many.features.tuning, one.features.tuning) << w;
    EXPECT_EQ(many.onset_envelope, one.onset_envelope) << w;
  }
  // The chroma's pass with the power spectrogram computed again (a long song's way) and kept.
  for (int w : {1, 2}) {
    const FrameAnalysis again = analyze_frames(a, true, true, true, w, 0);
    EXPECT_EQ(again.features.values, one.features.values) << w;
    EXPECT_EQ(again.onset_envelope, one.onset_envelope) << w;
  }
  EXPECT_NEAR(one.features.tuning, 0.1, 0.1);
}

TEST(Features, PerBeatAndPerSegmentVectors) {
  // Frames whose feature 0 equals the frame index: the per-segment mean and the Hamming-weighted
  // per-beat mean can be checked by hand.
  FrameFeatures ff;
  ff.frame_rate_hz = 10.0;  // 10 frames per second
  ff.frames = 100;
  ff.values.assign(ff.frames * kFrameFeatureDim, 0.0f);
  for (std::size_t t = 0; t < ff.frames; ++t) ff.values[t * kFrameFeatureDim] = static_cast<float>(t);
  const std::vector<double> beats = {2.0, 3.0, 5.0};
  const MusicFeatures mf = features_from_frames(ff, 10.0, beats);
  ASSERT_EQ(mf.per_beat.size(), 3u);
  ASSERT_EQ(mf.per_segment.size(), 2u);
  // symmetric window around frame 20 -> weighted mean 20
  EXPECT_NEAR(mf.per_beat[0][0], 20.0, 1e-4);
  EXPECT_FLOAT_EQ(mf.per_beat[0][52], 1.0f);  // interval to the next beat
  EXPECT_FLOAT_EQ(mf.per_beat[2][52], 2.0f);  // last beat: previous interval
  // segment [2, 3): frames 20..29 -> mean 24.5, duration 1
  EXPECT_NEAR(mf.per_segment[0][0], 24.5, 1e-4);
  EXPECT_FLOAT_EQ(mf.per_segment[0][52], 1.0f);
  EXPECT_NEAR(mf.per_segment[1][0], 39.5, 1e-4);
  // a beat at the start: only frames inside the audio count (0..4), Hamming-weighted
  const MusicFeatures edge = features_from_frames(ff, 10.0, {0.0, 1.0});
  double num = 0, den = 0;
  for (int f = 0; f <= 4; ++f) {
    const double w = 0.54 + 0.46 * std::cos(2 * std::numbers::pi * (f / 10.0) / 0.8);
    num += w * f;
    den += w;
  }
  EXPECT_NEAR(edge.per_beat[0][0], num / den, 1e-4);
}

TEST(Features, AMergedSegmentIsTheSegmentOfTheCoarserGrid) {
  // Frames with smooth, varied features (43.07 frames/s as the analysis), beats at uneven times
  // off the frame grid: merging beats' segments gives what features_from_frames computes on the
  // coarser grid itself, within a frame's share at each inner beat.
  FrameFeatures ff;
  ff.frame_rate_hz = 22050.0 / 512;
  ff.frames = 1000;
  ff.values.assign(ff.frames * kFrameFeatureDim, 0.0f);
  for (std::size_t t = 0; t < ff.frames; ++t)
    for (int c = 0; c < kFrameFeatureDim; ++c)
      ff.values[t * kFrameFeatureDim + c] = static_cast<float>(std::sin(0.05 * t * (c + 1)) + 0.01 * c);
  std::vector<double> beats;
  for (double t = 0.31; t < 22.0; t += 0.47 + 0.05 * std::sin(t)) beats.push_back(t);
  const MusicFeatures fine = features_from_frames(ff, 23.2, beats);
  for (std::size_t k : {2u, 3u}) {
    std::vector<double> grid;
    for (std::size_t b = 0; b < beats.size(); b += k) grid.push_back(beats[b]);
    const MusicFeatures coarse = features_from_frames(ff, 23.2, grid);
    for (std::size_t i = 0; i + 1 < grid.size(); ++i) {
      const StepFeatures m = merged_segment(fine.per_segment, beats, i * k, (i + 1) * k);
      EXPECT_FLOAT_EQ(m[kFrameFeatureDim], coarse.per_segment[i][kFrameFeatureDim]) << k << " " << i;
      // A frame's weight is off by at most 1 / (frames in the segment) at each inner beat.
      const double frames = (grid[i + 1] - grid[i]) * ff.frame_rate_hz;
      for (int c = 0; c < kFrameFeatureDim; ++c)
        EXPECT_NEAR(m[c], coarse.per_segment[i][c], 2.0 * (k - 1) / frames) << k << " " << i << " " << c;
    }
  }
  EXPECT_THROW(merged_segment(fine.per_segment, beats, 3, 3), Error);
  EXPECT_THROW(merged_segment(fine.per_segment, beats, 0, beats.size()), Error);
}

TEST(Features, ExtractRequiresTwoBeatsInside) {
  const Audio a = make_audio(tone(3.0, 300.0));
  EXPECT_THROW(extract_features(a, {1.0}), df::Error);
  EXPECT_THROW(extract_features(a, {1.0, 10.0}), df::Error);  // second beat outside: dropped
  const MusicFeatures mf = extract_features(a, {0.5, 1.0, 1.5, 20.0});
  EXPECT_EQ(mf.per_beat.size(), 3u);
  EXPECT_EQ(mf.per_segment.size(), 2u);
  for (const auto& v : mf.per_beat) for (float x : v) EXPECT_TRUE(std::isfinite(x));
}

TEST(Features, AnalyzeMusicSharesOneAnalysis) {
  std::vector<double> clicks;
  for (double t = 0.5; t < 14.5; t += 0.5) clicks.push_back(t);
  const Audio a = make_audio(test::click_track(15.0, 22050, clicks, 0.05));
  const AnalysisResult r = analyze_music(a);
  EXPECT_GT(r.beats.beat_times_s.size(), 20u);
  EXPECT_EQ(r.features.per_beat.size(), r.beats.beat_times_s.size());
  EXPECT_EQ(r.features.per_segment.size(), r.beats.beat_times_s.size() - 1);
  // same as the two-step path
  const MusicFeatures two = extract_features(a, track_beats(a).beat_times_s);
  ASSERT_EQ(two.per_beat.size(), r.features.per_beat.size());
  for (std::size_t i = 0; i < two.per_beat.size(); ++i) {
    for (int d = 0; d < kStepFeatureDim; ++d) EXPECT_FLOAT_EQ(two.per_beat[i][d], r.features.per_beat[i][d]);
  }
}

}  // namespace
}  // namespace df::audio

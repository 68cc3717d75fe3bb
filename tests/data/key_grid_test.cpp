// data/key_grid.h: a pair on every k-th of its beats.
#include "data/key_grid.h"

#include <gtest/gtest.h>

#include "base/error.h"

namespace {

using df::data::PairRecord;

PairRecord five_beats() {
  PairRecord r;
  r.name = "p";
  r.beat_times_s = {0.0, 0.5, 1.1, 1.6, 2.3};
  for (std::size_t b = 0; b < r.beat_times_s.size(); ++b) {
    df::audio::StepFeatures f{};
    f.fill(static_cast<float>(b));
    r.per_beat.push_back(f);
    df::motion::Pose p;
    p.root_translation_m = {static_cast<double>(b), 0, 0};
    r.key_poses.push_back(p);
    if (b + 1 < r.beat_times_s.size()) {
      df::audio::StepFeatures s{};
      s.fill(10.0f * static_cast<float>(b));
      s[df::audio::kFrameFeatureDim] = static_cast<float>(r.beat_times_s[b + 1] - r.beat_times_s[b]);
      r.per_segment.push_back(s);
    }
  }
  return r;
}

TEST(key_grid_test, every_second_beat_keeps_the_keys_and_merges_the_segments) {
  EXPECT_EQ(df::data::key_grid_beats(5, 2, 0), (std::vector<std::size_t>{0, 2, 4}));
  EXPECT_EQ(df::data::key_grid_beats(5, 2, 1), (std::vector<std::size_t>{1, 3}));
  EXPECT_EQ(df::data::key_grid_beats(5, 1, 0).size(), 5u);
  const PairRecord r = five_beats();
  const df::data::KeyGridPair g = df::data::key_grid_pair(r, {0, 2, 4}, false);
  EXPECT_EQ(g.times_s, (std::vector<double>{0.0, 1.1, 2.3}));
  ASSERT_EQ(g.key_poses.size(), 3u);
  EXPECT_EQ(g.key_poses[1].root_translation_m.x, 2.0);
  ASSERT_EQ(g.per_beat.size(), 3u);
  EXPECT_EQ(g.per_beat[1][0], 2.0f);  // the pair's vector at beat 2
  EXPECT_FLOAT_EQ(g.per_beat[0][df::audio::kFrameFeatureDim], 1.1f);  // the interval to the next key
  ASSERT_EQ(g.per_segment.size(), 2u);
  // Segments 0 and 1 (0.5 s of 0, 0.6 s of 10) weighted by their durations.
  EXPECT_NEAR(g.per_segment[0][0], 10.0 * 0.6 / 1.1, 1e-5);
  EXPECT_FLOAT_EQ(g.per_segment[0][df::audio::kFrameFeatureDim], 1.1f);
  EXPECT_TRUE(g.segments.empty());  // no labels asked for
  EXPECT_THROW(df::data::key_grid_pair(r, {3}, false), df::Error);
  EXPECT_THROW(df::data::key_grid_pair(r, {0, 5}, false), df::Error);
  EXPECT_THROW(df::data::key_grid_beats(5, 0, 0), df::Error);
}

}  // namespace

#include "data/key_grid.h"

#include "base/error.h"
#include "curves/fit.h"

namespace df::data {

std::vector<std::size_t> key_grid_beats(std::size_t num_beats, int k, int phase) {
  if (k < 1 || phase < 0) throw internal_error("key_grid_beats: k ", k, ", phase ", phase);
  std::vector<std::size_t> idx;
  for (auto b = static_cast<std::size_t>(phase); b < num_beats; b += static_cast<std::size_t>(k)) idx.push_back(b);
  return idx;
}

KeyGridPair key_grid_pair(const PairRecord& r, const std::vector<std::size_t>& beats, bool fit_labels) {
  if (beats.size() < 2 || beats.back() >= r.beat_times_s.size() || r.per_beat.size() != r.beat_times_s.size() ||
      r.key_poses.size() != r.beat_times_s.size() || r.per_segment.size() + 1 != r.beat_times_s.size())
    throw internal_error("key_grid_pair: ", beats.size(), " grid beats of pair '", r.name, "' (", r.beat_times_s.size(),
                         " beats, ", r.per_beat.size(), " beat vectors, ", r.per_segment.size(), " segments)");
  KeyGridPair g;
  for (const std::size_t b : beats) {
    g.times_s.push_back(r.beat_times_s[b]);
    g.key_poses.push_back(r.key_poses[b]);
  }
  for (std::size_t i = 0; i < beats.size(); ++i) {
    audio::StepFeatures f = r.per_beat[beats[i]];
    f[audio::kFrameFeatureDim] = static_cast<float>(audio::beat_interval_s(g.times_s, i));
    g.per_beat.push_back(f);
    if (i + 1 < beats.size())
      g.per_segment.push_back(audio::merged_segment(r.per_segment, r.beat_times_s, beats[i], beats[i + 1]));
  }
  if (fit_labels) g.segments = curves::fit_curves(r.motion, g.times_s, curves::FitOptions{}).segments;  // prepare's
  return g;
}

}  // namespace df::data

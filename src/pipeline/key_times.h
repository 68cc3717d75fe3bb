// The key times of a dance: the music's beats thinned to a dancer's tempo and extended to cover
// the whole song (docs/GENERATE.md).
#pragma once

#include <vector>

namespace df::pipeline {

// The grid's step: the median interval of >= 2 beats (the upper one of an even count).
double beat_step_s(const std::vector<double>& beats);

// The key grid: the music's beats, or every k-th of them when their tempo is above
// max_key_bpm (k the smallest with tempo / k <= max_key_bpm). The model learned from dances whose
// beat grids lie at 84-130 BPM (all but 4 of the 28 train pairs; docs/DATA.md), and it moves
// about as much per key as they do per beat, so a song tracked at 150-180 BPM would be danced at
// twice a dancer's speed; dancers take such songs at half time. 0 = every beat. `every`
// receives k.
std::vector<double> key_grid(const std::vector<double>& beats, double max_key_bpm, int* every);

// Extends the beat grid to the whole song so that the dance starts and ends with the music:
// beats continue backwards from the first beat (and forwards from the last) at the median beat
// interval while they stay at least half an interval inside the song, and a key is added at 0 s
// and at the end (the duration minus 1 ms) when no beat is within 1 ms of it. So no added key is
// closer than half an interval to its neighbour, except where the music's own first (last) beat
// is within half an interval of the song's start (end): that added key is then a "hold", its
// pose the neighbouring key's pose repeated and its segment without inner offsets, so the dance
// starts (ends) still instead of jumping from an unrelated pose (docs/GENERATE.md).
struct KeyTimes {
  std::vector<double> times;
  int added = 0;
  bool hold_first = false, hold_last = false;
};
KeyTimes cover_song(const std::vector<double>& beats, double duration_s);

}  // namespace df::pipeline

#include "pipeline/key_times.h"

#include <algorithm>
#include <cmath>

namespace df::pipeline {

double beat_step_s(const std::vector<double>& beats) {
  std::vector<double> iv;
  for (size_t i = 1; i < beats.size(); ++i) iv.push_back(beats[i] - beats[i - 1]);
  std::nth_element(iv.begin(), iv.begin() + iv.size() / 2, iv.end());
  return iv[iv.size() / 2];
}

std::vector<double> key_grid(const std::vector<double>& beats, double max_key_bpm, int* every) {
  *every = 1;
  if (max_key_bpm <= 0 || beats.size() < 3) return beats;
  const double tempo = 60.0 / beat_step_s(beats);
  *every = std::max(1, static_cast<int>(std::ceil(tempo / max_key_bpm - 1e-9)));
  if (*every == 1) return beats;
  std::vector<double> out;
  for (size_t i = 0; i < beats.size(); i += static_cast<size_t>(*every)) out.push_back(beats[i]);
  return out.size() >= 2 ? out : beats;
}

KeyTimes cover_song(const std::vector<double>& beats, double duration_s) {
  const double step = beat_step_s(beats);
  const double end = std::max(beats.back(), duration_s - 1e-3);
  KeyTimes k;
  std::vector<double> front, back;
  for (double t = beats.front() - step; t >= 0.5 * step; t -= step) front.push_back(t);
  const double earliest = front.empty() ? beats.front() : front.back();
  if (earliest > 1e-3) {
    front.push_back(0.0);
    k.hold_first = earliest < 0.5 * step;
  }
  for (double t = beats.back() + step; t <= end - 0.5 * step; t += step) back.push_back(t);
  const double latest = back.empty() ? beats.back() : back.back();
  if (latest < end - 1e-3) {
    back.push_back(end);
    k.hold_last = end - latest < 0.5 * step;
  }
  k.times.assign(front.rbegin(), front.rend());
  k.times.insert(k.times.end(), beats.begin(), beats.end());
  k.times.insert(k.times.end(), back.begin(), back.end());
  k.added = static_cast<int>(front.size() + back.size());
  return k;
}

}  // namespace df::pipeline

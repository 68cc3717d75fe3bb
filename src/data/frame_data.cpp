#include "data/frame_data.h"

#include <algorithm>
#include <cmath>

#include "audio/audio.h"
#include "audio/features.h"
#include "base/error.h"

namespace df::data {

std::vector<model::FrameFeatures> shifted_frame_features(const std::vector<model::FrameFeatures>& framewise,
                                                         double frame_rate_hz, double start_s,
                                                         std::int64_t num_frames, double out_fps,
                                                         double window_s) {
  if (framewise.empty()) throw input_error("shifted_frame_features: no framewise features");
  if (!(frame_rate_hz > 0) || !(out_fps > 0) || !(window_s > 0) || !std::isfinite(start_s) || num_frames < 0)
    throw input_error("shifted_frame_features: rates and window must be positive, start finite, count >= 0");
  // The same windows as model::curve_to_frames_features, centred on start_s + k / out_fps.
  return model::windowed_frame_features(framewise, frame_rate_hz, start_s, num_frames, out_fps, window_s);
}

std::int64_t pair_frame_count(const data::PairRecord& pair, double fps) {
  if (pair.motion.frames.empty()) return 0;
  return static_cast<std::int64_t>(std::floor(pair.motion.duration_s() * fps + 1e-9)) + 1;
}

PairFrames pair_frame_data(const data::PairRecord& pair, double fps) {
  if (pair.motion.frames.empty()) throw input_error("pair '", pair.name, "': no dense motion");
  if (pair.audio_path.empty()) throw input_error("pair '", pair.name, "': no audio file recorded");
  const audio::Audio a = audio::load_audio(pair.audio_path);
  const audio::FrameAnalysis fa = audio::analyze_frames(a, false, true);
  std::vector<model::FrameFeatures> framewise(fa.features.frames);
  for (std::size_t t = 0; t < fa.features.frames; ++t)
    std::copy_n(fa.features.frame(t), audio::kFrameFeatureDim, framewise[t].begin());
  PairFrames out;
  const std::int64_t n = pair_frame_count(pair, fps);
  out.features = shifted_frame_features(framewise, fa.features.frame_rate_hz, pair.motion_start_s, n, fps);
  out.poses.reserve(static_cast<std::size_t>(n));
  for (std::int64_t k = 0; k < n; ++k) out.poses.push_back(pair.motion.sample(k / fps));
  return out;
}

}  // namespace df::data

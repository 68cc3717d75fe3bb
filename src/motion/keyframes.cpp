#include "motion/keyframes.h"

#include <cmath>
#include <sstream>

#include "base/error.h"

namespace df::motion {

namespace {
template <typename T>
std::string track_error(const Track<T>& tr, const std::string& name) {
  std::ostringstream os;
  const size_t per_key = tr.interpolation == Interpolation::kCubicSpline ? 3 : 1;
  if (tr.times_s.empty()) return name + ": no keys";
  if (tr.values.size() != per_key * tr.times_s.size()) {
    os << name << ": " << tr.values.size() << " values for " << tr.times_s.size() << " keys";
    return os.str();
  }
  for (size_t k = 0; k < tr.times_s.size(); ++k) {
    if (!std::isfinite(tr.times_s[k]) || tr.times_s[k] < 0 ||
        (k > 0 && !(tr.times_s[k] > tr.times_s[k - 1]))) {
      os << name << ": key " << k << " time " << tr.times_s[k] << " is not increasing";
      return os.str();
    }
  }
  for (const auto& v : tr.values) {
    if (!is_finite(v)) return name + ": a value is not finite";
  }
  return {};
}
}  // namespace

double Keyframes::duration_s() const {
  double d = root_translation_m.times_s.empty() ? 0 : root_translation_m.times_s.back();
  for (const auto& r : rotations) {
    if (!r.times_s.empty()) d = std::max(d, r.times_s.back());
  }
  return d;
}

std::string Keyframes::validation_error() const {
  auto e = track_error(root_translation_m, "root translation");
  if (!e.empty()) return e;
  for (int j = 0; j < kNumJoints; ++j) {
    e = track_error(rotations[j], std::string(smpl_skeleton().names[j]) + " rotation");
    if (!e.empty()) return e;
  }
  return {};
}

void Keyframes::validate(const std::string& what) const {
  auto e = validation_error();
  if (!e.empty()) throw internal_error(what, ": invalid keyframes: ", e);
}

namespace {
std::vector<double> frame_times(const MotionClip& clip) {
  const int n = clip.num_frames();
  std::vector<double> times(n);
  for (int t = 0; t < n; ++t) times[t] = t / clip.fps;
  return times;
}
}  // namespace

Track<Vec3> root_track_from_clip(const MotionClip& clip) {
  Track<Vec3> tr;
  tr.times_s = frame_times(clip);
  tr.values.reserve(clip.frames.size());
  for (const auto& f : clip.frames) tr.values.push_back(f.root_translation_m);
  return tr;
}

Track<Quat> rotation_track_from_clip(const MotionClip& clip, int j) {
  Track<Quat> tr;
  tr.times_s = frame_times(clip);
  tr.values.reserve(clip.frames.size());
  for (const auto& f : clip.frames) tr.values.push_back(normalized(f.local_rotations[j]));
  canonicalize_signs(tr.values);
  return tr;
}

Keyframes keyframes_from_clip(const MotionClip& clip) {
  Keyframes k;
  k.root_translation_m = root_track_from_clip(clip);
  for (int j = 0; j < kNumJoints; ++j) k.rotations[j] = rotation_track_from_clip(clip, j);
  return k;
}

}  // namespace df::motion

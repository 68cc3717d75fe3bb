// Keyframed animation channels, the form every animation writer takes (glTF, and anything
// else keyed): LINEAR keys at frames, or CUBICSPLINE keys that hold Hermite curves exactly
// (glTF 2.0 Appendix C: per key an in-tangent, the value and an out-tangent, tangents in
// units per second).
#pragma once

#include <string>
#include <vector>

#include "motion/clip.h"

namespace df::motion {

enum class Interpolation { kLinear, kCubicSpline };

template <typename T>
struct Track {
  Interpolation interpolation = Interpolation::kLinear;
  std::vector<double> times_s;  // strictly increasing, >= 0
  // kLinear: one value per key. kCubicSpline: three per key, in the glTF order
  // (in-tangent, value, out-tangent); tangents are derivatives in units per second.
  std::vector<T> values;
  int num_keys() const { return static_cast<int>(times_s.size()); }
  T value(int key) const {
    return values[interpolation == Interpolation::kCubicSpline ? 3 * key + 1 : key];
  }
};

struct Keyframes {
  Track<Vec3> root_translation_m;
  PerJoint<Track<Quat>> rotations;

  double duration_s() const;
  // Empty when valid, else the problem: time not increasing or negative, value counts that do
  // not match the key counts, non-finite values.
  std::string validation_error() const;
  void validate(const std::string& what) const;
};

// LINEAR keys at every frame of the clip (rotations sign-canonicalised along time).
Keyframes keyframes_from_clip(const MotionClip& clip);
// Its tracks one at a time: the root translation, and joint j's rotation (normalised,
// hemisphere-continuous), LINEAR keys at every frame.
Track<Vec3> root_track_from_clip(const MotionClip& clip);
Track<Quat> rotation_track_from_clip(const MotionClip& clip, int joint);

}  // namespace df::motion

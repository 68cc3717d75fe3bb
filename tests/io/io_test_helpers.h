// Helpers of the io tests: test motions and position comparisons.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "motion/clip.h"
#include "test_util.h"

namespace df::test {

// CTest should set DANCEFORMER_SOURCE_DIR and DANCEFORMER_BIN (cmake/danceformer_helpers.cmake);
// where it does not (a list-valued ENVIRONMENT property loses all but its first entry), find
// them from this test binary: build/bin/test_x -> build/CMakeCache.txt's CMAKE_HOME_DIRECTORY
// and build/bin/danceformer.
inline bool ensure_test_environment() {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return false;
  if (!std::getenv("DANCEFORMER_BIN")) {
    ::setenv("DANCEFORMER_BIN", (self.parent_path() / "danceformer").c_str(), 0);
  }
  if (!std::getenv("DANCEFORMER_SOURCE_DIR")) {
    std::ifstream cache(self.parent_path().parent_path() / "CMakeCache.txt");
    const std::string key = "CMAKE_HOME_DIRECTORY:INTERNAL=";
    for (std::string line; std::getline(cache, line);) {
      if (line.rfind(key, 0) == 0) ::setenv("DANCEFORMER_SOURCE_DIR", line.substr(key.size()).c_str(), 0);
    }
  }
  return true;
}
inline const bool kTestEnvironmentReady = ensure_test_environment();

// A smooth random motion: every joint turns about a random axis by up to `max_angle_rad`,
// varying over time; the root travels. Deterministic for a seed.
inline motion::MotionClip random_clip(int frames, double fps, unsigned seed, double max_angle_rad = 1.2) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n;
  std::uniform_real_distribution<double> u(0, 1);
  motion::MotionClip clip;
  clip.fps = fps;
  std::array<motion::Vec3, motion::kNumJoints> axis;
  std::array<double, motion::kNumJoints> phase, freq;
  for (int j = 0; j < motion::kNumJoints; ++j) {
    axis[j] = motion::normalized(motion::Vec3{n(rng), n(rng), n(rng)});
    phase[j] = 6.28 * u(rng);
    freq[j] = 0.3 + 2 * u(rng);
  }
  for (int t = 0; t < frames; ++t) {
    const double time = t / fps;
    motion::Pose p;
    p.root_translation_m = {0.5 * std::sin(0.7 * time), 0.9 + 0.05 * std::sin(3 * time), 0.3 * time};
    for (int j = 0; j < motion::kNumJoints; ++j) {
      p.local_rotations[j] = motion::from_axis_angle(axis[j], max_angle_rad * std::sin(freq[j] * time + phase[j]));
    }
    clip.frames.push_back(p);
  }
  return clip;
}

// Largest distance between the world joint positions of two clips, frame by frame (the clips
// must have the same number of frames).
inline double max_position_error_m(const motion::MotionClip& a, const motion::MotionClip& b) {
  const auto& sk = motion::smpl_skeleton();
  const auto pa = motion::joint_positions(sk, a), pb = motion::joint_positions(sk, b);
  double worst = 0;
  for (size_t t = 0; t < std::min(pa.size(), pb.size()); ++t) {
    for (int j = 0; j < motion::kNumJoints; ++j) worst = std::max(worst, motion::norm(pa[t][j] - pb[t][j]));
  }
  return worst;
}

// The expected joint positions for tools/blender/check_import.py at some frames.
inline nlohmann::json expected_positions_json(const motion::MotionClip& clip, const std::vector<int>& frames) {
  const auto& sk = motion::smpl_skeleton();
  nlohmann::json doc = {{"fps", clip.fps}, {"frames", frames}};
  for (int j = 0; j < motion::kNumJoints; ++j) doc["joints"].push_back(std::string(sk.names[j]));
  for (int f : frames) {
    const auto w = motion::forward_kinematics(sk, clip.frames.at(f));
    nlohmann::json fr = nlohmann::json::array();
    for (const auto& p : w.positions_m) fr.push_back({p.x, p.y, p.z});
    doc["positions_m"].push_back(fr);
  }
  return doc;
}

}  // namespace df::test

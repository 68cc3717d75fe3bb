#include "bundled.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <system_error>

#include "motion/skeleton.h"

namespace df::cli {

namespace fs = std::filesystem;

fs::path exe_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : p.parent_path();
}

fs::path find_bundled(const fs::path& rel) {
  std::vector<fs::path> candidates;
  if (const fs::path dir = exe_dir(); !dir.empty()) {
    candidates.push_back(dir / ".." / ".." / rel);
    candidates.push_back(dir / ".." / "share" / "danceformer" / rel.filename());
  }
  candidates.push_back(rel);
  for (const auto& c : candidates)
    if (fs::exists(c)) return fs::weakly_canonical(c);
  return candidates.front();
}

fs::path resolve_model(const std::string& given) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("DANCEFORMER_MODEL"); env && *env) return env;
  return find_bundled(fs::path("models") / "danceformer-default.dfm");
}

double median_lowest_joint_m(const std::vector<motion::Pose>& poses) {
  if (poses.empty()) return 0;
  std::vector<double> low;
  low.reserve(poses.size());
  for (const auto& k : poses) {
    const auto p = motion::forward_kinematics(motion::smpl_skeleton(), k).positions_m;
    double m = p[0].y;
    for (const auto& q : p) m = std::min(m, q.y);
    low.push_back(m);
  }
  std::nth_element(low.begin(), low.begin() + low.size() / 2, low.end());
  return low[low.size() / 2];
}

void ground(std::vector<motion::Pose>& poses) {
  const double off = median_lowest_joint_m(poses);
  if (!std::isfinite(off)) return;
  for (auto& k : poses) k.root_translation_m.y -= off;
}

curves::RawCurves raw_curves(const std::vector<double>& beat_times_s, const std::vector<motion::Pose>& key_poses,
                             const std::vector<model::CurveParamVector>& params, const std::string& what) {
  curves::RawCurves raw;
  raw.beat_times_s = beat_times_s;
  raw.key_poses = key_poses;
  raw.segments.resize(params.size());
  for (size_t s = 0; s < params.size(); ++s)
    for (int c = 0; c < curves::kNumCurves; ++c) {
      const float* p = params[s].data() + c * model::kParamsPerCurve;
      raw.segments[s][static_cast<size_t>(c)] = {p[0], p[1], p[2], p[3], p[4], p[5], p[6]};
    }
  raw.validate(what);
  return raw;
}

curves::Curves grounded_curves(curves::RawCurves raw) {
  curves::Curves c(raw);
  const double off = median_lowest_joint_m(c.sample(30).frames);
  if (!std::isfinite(off) || std::abs(off) <= 1e-4) return c;
  for (auto& k : raw.key_poses) k.root_translation_m.y -= off;
  return curves::Curves(raw);
}

motion::MotionClip dance_motion(const motion::MotionClip& dense, bool cleanup, cleanup::CleanupReport* report) {
  if (!cleanup) return dense;
  cleanup::CleanupResult r = cleanup::clean_motion(dense);
  if (report) *report = std::move(r.report);
  return std::move(r.clip);
}

motion::MotionClip dance_motion(const curves::Curves& curves, double fps, bool cleanup, cleanup::CleanupReport* report) {
  motion::MotionClip dense = curves.sample(fps);
  if (!cleanup) return dense;
  cleanup::CleanupResult r = cleanup::clean_motion(std::move(dense));  // in place: one clip in memory
  if (report) *report = std::move(r.report);
  return std::move(r.clip);
}

}  // namespace df::cli

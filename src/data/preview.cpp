#include "data/preview.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "base/error.h"
#include "base/file.h"
#include "render/render.h"

namespace df::data {

namespace {

using motion::Vec3;
using render::Rgb8;

constexpr Rgb8 kLeft{80, 140, 255}, kRight{255, 80, 80}, kCentre{90, 220, 90}, kWhite{235, 235, 235},
    kFrame{70, 70, 70}, kBackground{24, 24, 24};

}  // namespace

void write_retarget_preview(const std::filesystem::path& png, const DwmSequence& seq,
                            const RetargetResult& result, const std::vector<int>& frames_in,
                            int panel_px) {
  const motion::Skeleton& sk = motion::smpl_skeleton();
  const int n = std::max<int>(1, static_cast<int>(frames_in.size()));
  render::Image img(n * panel_px, 3 * panel_px);
  render::fill(img, kBackground);
  const int last = static_cast<int>(std::min(seq.positions_cm.size(), result.clip.frames.size())) - 1;
  for (int c = 0; c < static_cast<int>(frames_in.size()); ++c) {
    const int f = std::clamp(frames_in[c], 0, std::max(0, last));
    motion::Pose pose = result.clip.frames[f];
    pose.root_translation_m.y -= result.floor_shift_per_frame_m[static_cast<size_t>(f)];  // back into the data's frame
    const auto w = motion::forward_kinematics(sk, pose);
    // The dancer's frame: forward from the pelvis (rest +z), horizontal.
    Vec3 fwd = motion::rotate(pose.local_rotations[0], Vec3{0, 0, 1});
    fwd.y = 0;
    fwd = motion::normalized(fwd);
    const Vec3 left = motion::cross(Vec3{0, 1, 0}, fwd);  // right-handed, y up
    const Vec3 centre = pose.root_translation_m;
    const double px_per_m = panel_px / 2.1;
    auto project = [&](const Vec3& p, int row, bool side) {
      const Vec3 d = p - centre;
      const double u = side ? motion::dot(d, fwd) : motion::dot(d, left);
      const double x = c * panel_px + panel_px / 2.0 + u * px_per_m;
      const double y = row * panel_px + panel_px * 0.45 - d.y * px_per_m;
      return std::pair<double, double>{x, y};
    };
    // Panel borders.
    for (int row = 0; row < 3; ++row) {
      for (int i = 0; i < panel_px; ++i) {
        render::put_pixel(img, c * panel_px + i, row * panel_px, kFrame);
        render::put_pixel(img, c * panel_px, row * panel_px + i, kFrame);
      }
    }
    std::array<Vec3, kDwmJoints> obs;
    for (int j = 0; j < kDwmJoints; ++j) obs[j] = seq.positions_cm[f][j] * 0.01;
    // Upstream chains (../shared/data/README.md), side A = right, B = left.
    using namespace dwm;
    const Vec3 head_c = (obs[kHeadLeft] + obs[kHeadRight]) * 0.5;
    const Vec3 sh_mid = (obs[kLShoulder] + obs[kRShoulder]) * 0.5;
    struct Seg { Vec3 a, b; Rgb8 col; };
    std::vector<Seg> obs_segs = {
        {obs[kHeadRight], obs[kHeadLeft], kCentre}, {head_c, sh_mid, kCentre},
        {obs[kLowerSpine], sh_mid, kCentre}, {obs[kLowerSpine], obs[kRHip], kRight},
        {obs[kLowerSpine], obs[kLHip], kLeft},
    };
    const int chainR[] = {kRShoulder, kRElbow, kRForearm, kRWrist}, chainL[] = {kLShoulder, kLElbow, kLForearm, kLWrist};
    const int legR[] = {kRHip, kRKnee, kRAnkle, kRHeel, kRToe}, legL[] = {kLHip, kLKnee, kLAnkle, kLHeel, kLToe};
    for (int i = 0; i + 1 < 4; ++i) obs_segs.push_back({obs[chainR[i]], obs[chainR[i + 1]], kRight});
    for (int i = 0; i + 1 < 4; ++i) obs_segs.push_back({obs[chainL[i]], obs[chainL[i + 1]], kLeft});
    for (int i = 0; i + 1 < 5; ++i) obs_segs.push_back({obs[legR[i]], obs[legR[i + 1]], kRight});
    for (int i = 0; i + 1 < 5; ++i) obs_segs.push_back({obs[legL[i]], obs[legL[i + 1]], kLeft});
    obs_segs.push_back({obs[kRAnkle], obs[kRToe], kRight});
    obs_segs.push_back({obs[kLAnkle], obs[kLToe], kLeft});
    obs_segs.push_back({obs[kRShoulder], obs[kLShoulder], kCentre});
    for (const auto& s : obs_segs) {
      const auto [x0, y0] = project(s.a, 0, false);
      const auto [x1, y1] = project(s.b, 0, false);
      render::draw_line(img, x0, y0, x1, y1, s.col);
    }
    for (int j = 0; j < kDwmJoints; ++j) {
      const bool right = (j >= 3 && j <= 11) || j == kRHandMarker || j == kHeadRight;
      const bool leftp = (j >= 12 && j <= 20) || j == kLForearmMarker || j == kHeadLeft;
      const auto col = right ? kRight : leftp ? kLeft : kCentre;
      const int r = (j == kRToe || j == kLToe) ? 4 : 2;
      const auto [x, y] = project(obs[j], 0, false);
      render::draw_dot(img, static_cast<int>(x), static_cast<int>(y), r, col);
      const auto [xs, ys] = project(obs[j], 2, true);
      render::draw_dot(img, static_cast<int>(xs), static_cast<int>(ys), r, kWhite);
    }
    // The retargeted skeleton, rows 2 and 3.
    for (int j = 1; j < motion::kNumJoints; ++j) {
      const std::string_view name = sk.names[j];
      const auto col = name.rfind("L_", 0) == 0 ? kLeft : name.rfind("R_", 0) == 0 ? kRight : kCentre;
      const Vec3 a = w.positions_m[sk.parents[j]], b = w.positions_m[j];
      for (int row : {1, 2}) {
        const auto [x0, y0] = project(a, row, row == 2);
        const auto [x1, y1] = project(b, row, row == 2);
        render::draw_line(img, x0, y0, x1, y1, col);
      }
      if (name == "L_Foot" || name == "R_Foot") {
        const auto [x, y] = project(b, 1, false);
        render::draw_dot(img, static_cast<int>(x), static_cast<int>(y), 4, col);
      }
    }
  }
  write_file_atomic(png, render::encode_png_string(img));
}

}  // namespace df::data

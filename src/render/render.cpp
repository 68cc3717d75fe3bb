#include "render/render.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "base/error.h"

namespace df::render {
namespace {

using motion::Pose;
using motion::Quat;
using motion::Vec3;

constexpr double kPi = 3.14159265358979323846;

// Radius (m) of the capsule that ends at joint j (from its parent), SMPL order.
double bone_radius(int j) {
  static constexpr std::array<double, 24> kR = {
      0.0,   0.075, 0.075, 0.085, 0.062, 0.062, 0.09,  0.048, 0.048, 0.095, 0.04,  0.04,
      0.05,  0.055, 0.055, 0.05,  0.05,  0.05,  0.042, 0.042, 0.036, 0.036, 0.034, 0.034};
  return kR[static_cast<size_t>(j)];
}

enum class Side { kCenter, kLeft, kRight };
Side side_of(int j) {
  const auto name = motion::smpl_skeleton().names[static_cast<size_t>(j)];
  if (name.starts_with("L_")) return Side::kLeft;
  if (name.starts_with("R_")) return Side::kRight;
  return Side::kCenter;
}

struct Rgb {
  double r, g, b;
};
Rgb side_color(Side s) {
  switch (s) {
    case Side::kLeft: return {70, 130, 230};
    case Side::kRight: return {225, 80, 70};
    default: return {235, 225, 205};
  }
}

struct Capsule {
  Vec3 a, b;       // world end points
  double ra, rb;   // world radii
  Rgb color;
  double depth;    // sort key
};

// The figure as capsules (bones + head) in world space.
std::vector<Capsule> figure_capsules(const Pose& pose) {
  const auto& sk = motion::smpl_skeleton();
  const motion::WorldPose wp = motion::forward_kinematics(sk, pose);
  std::vector<Capsule> caps;
  caps.reserve(26);
  for (int j = 1; j < motion::kNumJoints; ++j) {
    const int p = sk.parents[static_cast<size_t>(j)];
    const double r = bone_radius(j);
    const double rp = p == 0 ? r : std::min(r * 1.15, bone_radius(p));
    caps.push_back({wp.positions_m[static_cast<size_t>(p)], wp.positions_m[static_cast<size_t>(j)],
                    rp, r, side_color(side_of(j)), 0});
  }
  // Head: a sphere above the Head joint, along the head's own up axis.
  const int head = 15;
  const Vec3 centre = wp.positions_m[head] +
                      motion::rotate(wp.rotations[head], Vec3{0, 0.085, 0.02});
  caps.push_back({centre, centre, 0.105, 0.105, {240, 210, 170}, 0});
  return caps;
}

// Rasterises a 2-D capsule (screen segment with radii) calling fn(x, y, coverage, shade), where
// shade in [0, 1] is the fake cylinder normal term.
template <typename Fn>
void raster_capsule(double ax, double ay, double ar, double bx, double by, double br, int w, int h,
                    Fn&& fn) {
  const double rmax = std::max(ar, br);
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min(ax, bx) - rmax - 1)));
  const int x1 = std::min(w - 1, static_cast<int>(std::ceil(std::max(ax, bx) + rmax + 1)));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min(ay, by) - rmax - 1)));
  const int y1 = std::min(h - 1, static_cast<int>(std::ceil(std::max(ay, by) + rmax + 1)));
  const double dx = bx - ax, dy = by - ay;
  const double len2 = dx * dx + dy * dy;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5 - ax, py = y + 0.5 - ay;
      double t = len2 > 1e-12 ? (px * dx + py * dy) / len2 : 0.0;
      t = std::clamp(t, 0.0, 1.0);
      const double qx = px - t * dx, qy = py - t * dy;
      const double d = std::sqrt(qx * qx + qy * qy);
      const double r = ar + (br - ar) * t;
      const double cov = std::clamp(r - d + 0.5, 0.0, 1.0);
      if (cov <= 0) continue;
      const double u = std::min(1.0, d / std::max(r, 1e-6));
      fn(x, y, cov, std::sqrt(std::max(0.0, 1.0 - u * u)));
    }
  }
}

void blend(std::uint8_t* px, const Rgb& c, double a) {
  px[0] = static_cast<std::uint8_t>(std::clamp(px[0] + (c.r - px[0]) * a, 0.0, 255.0));
  px[1] = static_cast<std::uint8_t>(std::clamp(px[1] + (c.g - px[1]) * a, 0.0, 255.0));
  px[2] = static_cast<std::uint8_t>(std::clamp(px[2] + (c.b - px[2]) * a, 0.0, 255.0));
}

// Clips segment a-b to depth >= near in camera space; false when fully behind.
bool clip_near(const Camera& cam, Vec3& a, Vec3& b, double near_m) {
  const double da = motion::dot(a - cam.eye, cam.forward), db = motion::dot(b - cam.eye, cam.forward);
  if (da < near_m && db < near_m) return false;
  if (da < near_m) a = a + (b - a) * ((near_m - da) / (db - da));
  if (db < near_m) b = b + (a - b) * ((near_m - db) / (da - db));
  return true;
}

void draw_floor(const Camera& cam, Image& img) {
  const Rgb sky_top{38, 42, 52}, sky_low{78, 84, 98}, floor_c{168, 168, 160}, line_c{98, 100, 104},
      fog{96, 100, 110};
  const double f = cam.focal_px;
  for (int y = 0; y < img.height; ++y) {
    const double sy = -(y + 0.5 - img.height * 0.5) / f;
    for (int x = 0; x < img.width; ++x) {
      const double sx = (x + 0.5 - img.width * 0.5) / f;
      const Vec3 dir = cam.forward + cam.right * sx + cam.up * sy;
      std::uint8_t* px = img.at(x, y);
      Rgb c;
      if (dir.y < -1e-6 && cam.eye.y > 0) {
        const double t = -cam.eye.y / dir.y;
        const Vec3 p = cam.eye + dir * t;
        const double dist = t * motion::norm(dir);
        // Grid lines every 0.5 m; width grows with the pixel footprint so far lines stay visible.
        const double footprint = dist / f / std::max(0.15, -dir.y / motion::norm(dir));
        const double half = std::max(0.006, 0.6 * footprint);
        auto line_dist = [](double v) {
          const double m = v / 0.5 - std::floor(v / 0.5);
          return 0.5 * std::min(m, 1.0 - m);
        };
        const double d = std::min(line_dist(p.x), line_dist(p.z));
        const double a = std::clamp((half - d) / std::max(footprint, 1e-6) + 0.5, 0.0, 1.0);
        c = {floor_c.r + (line_c.r - floor_c.r) * a, floor_c.g + (line_c.g - floor_c.g) * a,
             floor_c.b + (line_c.b - floor_c.b) * a};
        const double fade = std::clamp((dist - 6.0) / 30.0, 0.0, 1.0);  // distance fog
        c = {c.r + (fog.r - c.r) * fade, c.g + (fog.g - c.g) * fade, c.b + (fog.b - c.b) * fade};
      } else {
        const double s = std::clamp(static_cast<double>(y) / img.height, 0.0, 1.0);
        c = {sky_top.r + (sky_low.r - sky_top.r) * s, sky_top.g + (sky_low.g - sky_top.g) * s,
             sky_top.b + (sky_low.b - sky_top.b) * s};
      }
      px[0] = static_cast<std::uint8_t>(c.r);
      px[1] = static_cast<std::uint8_t>(c.g);
      px[2] = static_cast<std::uint8_t>(c.b);
    }
  }
}

struct ScreenCap {
  double ax, ay, ar, bx, by, br;
};

bool to_screen(const Camera& cam, const Capsule& c, ScreenCap& s) {
  Vec3 a = c.a, b = c.b;
  if (!clip_near(cam, a, b, 0.05)) return false;
  const auto pa = cam.project(a), pb = cam.project(b);
  s = {pa.x, pa.y, c.ra * cam.focal_px / pa.depth, pb.x, pb.y, c.rb * cam.focal_px / pb.depth};
  return std::isfinite(s.ax) && std::isfinite(s.ay) && std::isfinite(s.bx) && std::isfinite(s.by) &&
         std::abs(s.ax) < 1e6 && std::abs(s.bx) < 1e6 && std::abs(s.ay) < 1e6 && std::abs(s.by) < 1e6;
}

}  // namespace

Camera::Projected Camera::project(const Vec3& p) const {
  const Vec3 d = p - eye;
  const double z = motion::dot(d, forward);
  const double zc = std::max(z, 1e-6);
  return {width * 0.5 + focal_px * motion::dot(d, right) / zc,
          height * 0.5 - focal_px * motion::dot(d, up) / zc, z};
}

Camera Camera::look_at(const Vec3& target, double distance_m, const RenderOptions& opt) {
  opt.validate();
  Camera c;
  const double el = opt.elevation_deg * kPi / 180.0;
  // From the front of the rest pose (+z), raised by the elevation angle.
  const Vec3 back{0, std::sin(el), std::cos(el)};
  c.eye = target + back * distance_m;
  c.forward = motion::normalized(target - c.eye);
  c.right = motion::normalized(motion::cross(c.forward, Vec3{0, 1, 0}));
  c.up = motion::cross(c.right, c.forward);
  c.width = opt.width;
  c.height = opt.height;
  c.focal_px = (opt.height * 0.5) / std::tan(opt.fov_y_deg * kPi / 360.0);
  return c;
}

namespace {
// Distance at which a sphere of radius r around the target fits the narrower field of view.
double fit_distance(double radius_m, const RenderOptions& opt) {
  const double half_y = opt.fov_y_deg * kPi / 360.0;
  const double half_x = std::atan(std::tan(half_y) * opt.width / opt.height);
  return radius_m * opt.margin / std::sin(std::min(half_x, half_y));
}
}  // namespace

std::vector<Camera> follow_cameras(const motion::MotionClip& clip, const RenderOptions& opt) {
  opt.validate();
  if (clip.frames.empty() || !(clip.fps > 0))
    throw usage_error("render: the clip to follow has no frames or a bad fps");
  const auto& sk = motion::smpl_skeleton();
  const size_t n = clip.frames.size();
  std::vector<motion::PerJoint<Vec3>> joints(n);
  for (size_t k = 0; k < n; ++k) joints[k] = motion::forward_kinematics(sk, clip.frames[k]).positions_m;
  // Gaussian-smoothed root path (x, z), truncated at 3 sigma, edges renormalised.
  // ref: a standard truncated Gaussian filter (scipy.ndimage.gaussian_filter1d, truncate=3).
  const double sigma = opt.follow_sigma_s * clip.fps;
  const int half = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> w(static_cast<size_t>(half) + 1);
  for (int i = 0; i <= half; ++i) w[static_cast<size_t>(i)] = sigma > 0 ? std::exp(-0.5 * i * i / (sigma * sigma)) : 1.0;
  std::vector<Vec3> target(n);
  double top = 0;
  for (size_t k = 0; k < n; ++k)
    for (const Vec3& p : joints[k]) top = std::max(top, p.y);
  const double mid_y = std::clamp(0.5 * top, 0.5, 1.5);
  for (size_t k = 0; k < n; ++k) {
    double sx = 0, sz = 0, sw = 0;
    const long long lo = std::max<long long>(0, static_cast<long long>(k) - half);
    const long long hi = std::min<long long>(static_cast<long long>(n) - 1, static_cast<long long>(k) + half);
    for (long long i = lo; i <= hi; ++i) {
      const double wi = w[static_cast<size_t>(std::llabs(i - static_cast<long long>(k)))];
      sx += wi * joints[static_cast<size_t>(i)][0].x;
      sz += wi * joints[static_cast<size_t>(i)][0].z;
      sw += wi;
    }
    target[k] = {sx / sw, mid_y, sz / sw};
  }
  // One distance for the whole dance: every joint (plus the body radius) and the floor under it
  // stays within the sphere around the frame's target.
  double radius = 0.5;
  for (size_t k = 0; k < n; ++k) {
    for (const Vec3& p : joints[k]) {
      radius = std::max(radius, motion::norm(p - target[k]) + 0.12);
      radius = std::max(radius, motion::norm(Vec3{p.x, 0, p.z} - target[k]) + 0.05);
    }
  }
  const double dist = fit_distance(radius, opt);
  std::vector<Camera> cams(n);
  for (size_t k = 0; k < n; ++k) cams[k] = Camera::look_at(target[k], dist, opt);
  return cams;
}

Camera pose_camera(const Pose& pose, const RenderOptions& opt) {
  opt.validate();
  const auto j = motion::forward_kinematics(motion::smpl_skeleton(), pose).positions_m;
  Vec3 lo = j[0], hi = j[0];
  for (const Vec3& p : j) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  lo.y = std::min(lo.y, 0.0);
  const Vec3 c = (lo + hi) * 0.5;
  double radius = 0.3;
  for (const Vec3& p : j) {
    radius = std::max(radius, motion::norm(p - c) + 0.12);
    radius = std::max(radius, motion::norm(Vec3{p.x, 0, p.z} - c) + 0.05);
  }
  return Camera::look_at(c, fit_distance(radius, opt), opt);
}

void render_pose(const Camera& cam, const Pose& pose, Image& img) {
  if (img.width != cam.width || img.height != cam.height || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    throw usage_error("render: image size ", img.width, "x", img.height, " does not match the camera's ",
                      cam.width, "x", cam.height);
  draw_floor(cam, img);
  std::vector<Capsule> caps = figure_capsules(pose);
  // Shadow: the capsules flattened onto the floor, accumulated in a coverage mask (max) so that
  // overlapping bones do not darken twice.
  std::vector<float> mask(static_cast<size_t>(img.width) * img.height, 0.f);
  for (const Capsule& c : caps) {
    Capsule s = c;
    s.a.y = 0.001;
    s.b.y = 0.001;
    ScreenCap sc;
    if (!to_screen(cam, s, sc)) continue;
    raster_capsule(sc.ax, sc.ay, sc.ar, sc.bx, sc.by, sc.br, img.width, img.height,
                   [&](int x, int y, double cov, double) {
                     float& m = mask[static_cast<size_t>(y) * img.width + x];
                     m = std::max(m, static_cast<float>(cov));
                   });
  }
  for (size_t i = 0; i < mask.size(); ++i) {
    if (mask[i] <= 0) continue;
    std::uint8_t* px = img.rgb.data() + i * 3;
    blend(px, {40, 40, 45}, 0.45 * mask[i]);
  }
  // Figure: painter's algorithm, far capsules first (depth of the capsule's middle).
  for (Capsule& c : caps) c.depth = motion::dot((c.a + c.b) * 0.5 - cam.eye, cam.forward);
  std::stable_sort(caps.begin(), caps.end(), [](const Capsule& a, const Capsule& b) { return a.depth > b.depth; });
  for (const Capsule& c : caps) {
    ScreenCap sc;
    if (!to_screen(cam, c, sc)) continue;
    // Depth cue: farther capsules slightly darker.
    const double cue = std::clamp(1.0 - 0.05 * (c.depth - 2.0), 0.7, 1.0);
    raster_capsule(sc.ax, sc.ay, sc.ar, sc.bx, sc.by, sc.br, img.width, img.height,
                   [&](int x, int y, double cov, double shade) {
                     const double k = cue * (0.35 + 0.65 * shade);
                     blend(img.at(x, y), {c.color.r * k, c.color.g * k, c.color.b * k}, cov);
                   });
  }
}

void fill(Image& img, Rgb8 c) {
  for (size_t i = 0; i + 2 < img.rgb.size(); i += 3) img.rgb[i] = c[0], img.rgb[i + 1] = c[1], img.rgb[i + 2] = c[2];
}

void put_pixel(Image& img, int x, int y, Rgb8 c) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  std::uint8_t* p = img.at(x, y);
  p[0] = c[0], p[1] = c[1], p[2] = c[2];
}

void draw_dot(Image& img, int x, int y, int r, Rgb8 c) {
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      if (dx * dx + dy * dy <= r * r) put_pixel(img, x + dx, y + dy, c);
}

void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb8 c) {
  const int n = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
  for (int i = 0; i <= n; ++i) {
    const double a = static_cast<double>(i) / n;
    draw_dot(img, static_cast<int>(std::lround(x0 + (x1 - x0) * a)), static_cast<int>(std::lround(y0 + (y1 - y0) * a)), 1, c);
  }
}

Image key_pose_strip(const std::vector<Pose>& poses, int thumb_w, int thumb_h, int max_poses, int per_row) {
  if (poses.empty()) throw usage_error("key-pose strip: no poses");
  if (max_poses < 1 || per_row < 1) throw usage_error("key-pose strip: max_poses and per_row must be >= 1");
  RenderOptions opt;
  opt.width = thumb_w;
  opt.height = thumb_h;
  opt.validate();
  std::vector<size_t> pick;
  const size_t n = poses.size();
  const size_t m = std::min(n, static_cast<size_t>(max_poses));
  for (size_t i = 0; i < m; ++i) pick.push_back(m == 1 ? 0 : (i * (n - 1)) / (m - 1));
  const int cols = static_cast<int>(std::min<size_t>(m, static_cast<size_t>(per_row)));
  const int rows = static_cast<int>((m + cols - 1) / cols);
  Image strip(cols * thumb_w, rows * thumb_h);
  Image thumb(thumb_w, thumb_h);
  for (size_t i = 0; i < m; ++i) {
    const Pose& p = poses[pick[i]];
    render_pose(pose_camera(p, opt), p, thumb);
    const int ox = static_cast<int>(i % cols) * thumb_w, oy = static_cast<int>(i / cols) * thumb_h;
    for (int y = 0; y < thumb_h; ++y) {
      std::memcpy(strip.at(ox, oy + y), thumb.at(0, y), static_cast<size_t>(thumb_w) * 3);
      strip.at(ox, oy + y)[0] = strip.at(ox, oy + y)[1] = strip.at(ox, oy + y)[2] = 20;  // separator
    }
  }
  return strip;
}

void RenderOptions::validate() const {
  if (width < 16 || width > 8192 || height < 16 || height > 8192)
    throw usage_error("render options: width x height ", width, "x", height, " is outside 16..8192");
  if (!(fov_y_deg > 1 && fov_y_deg < 170))
    throw usage_error("render options: fov_y_deg ", fov_y_deg, " is outside (1, 170)");
  // At +-90 degrees the view direction is vertical and the camera's right vector undefined.
  if (!(elevation_deg > -90 && elevation_deg < 90))
    throw usage_error("render options: elevation_deg ", elevation_deg, " is outside (-90, 90)");
  if (!(margin >= 1 && margin < 10)) throw usage_error("render options: margin ", margin, " is outside [1, 10)");
  if (!(follow_sigma_s >= 0 && std::isfinite(follow_sigma_s)))
    throw usage_error("render options: follow_sigma_s ", follow_sigma_s, " must be finite and >= 0");
}

}  // namespace df::render


#include "render/render.h"

#include <zlib.h>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <sstream>

#include "base/error.h"
#include "base/progress.h"

extern char** environ;

namespace df::render {
namespace {

using motion::Pose;
using motion::Quat;
using motion::Vec3;

constexpr double kPi = 3.14159265358979323846;

void check_options(const RenderOptions& o) {
  if (o.width < 16 || o.width > 8192 || o.height < 16 || o.height > 8192)
    throw usage_error("render: image size ", o.width, "x", o.height, " is outside 16..8192");
  if (!(o.fov_y_deg > 1 && o.fov_y_deg < 170))
    throw usage_error("render: field of view ", o.fov_y_deg, " deg is outside (1, 170)");
  if (!(o.margin >= 1 && o.margin < 10)) throw usage_error("render: margin must be in [1, 10)");
  if (!(o.follow_sigma_s >= 0 && std::isfinite(o.follow_sigma_s)))
    throw usage_error("render: follow_sigma_s must be finite and >= 0");
}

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

std::string spawn_error_text(int err) { return std::strerror(err); }

}  // namespace

Camera::Projected Camera::project(const Vec3& p) const {
  const Vec3 d = p - eye;
  const double z = motion::dot(d, forward);
  const double zc = std::max(z, 1e-6);
  return {width * 0.5 + focal_px * motion::dot(d, right) / zc,
          height * 0.5 - focal_px * motion::dot(d, up) / zc, z};
}

Camera Camera::look_at(const Vec3& target, double distance_m, const RenderOptions& opt) {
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
  check_options(opt);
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
  check_options(opt);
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

std::uint32_t png_crc32(const std::uint8_t* data, size_t n, std::uint32_t crc) {
  return static_cast<std::uint32_t>(::crc32(crc, data, static_cast<uInt>(n)));
}

std::string encode_png_string(const Image& img) {
  if (img.width <= 0 || img.height <= 0 || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    throw usage_error("png: bad image ", img.width, "x", img.height);
  std::string out = "\x89PNG\r\n\x1a\n";
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int i = 3; i >= 0; --i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  };
  auto chunk = [&](const char* type, const std::string& data) {
    be32(out, static_cast<std::uint32_t>(data.size()));
    const size_t start = out.size();
    out.append(type, 4);
    out += data;
    be32(out, png_crc32(reinterpret_cast<const std::uint8_t*>(out.data() + start), out.size() - start));
  };
  std::string ihdr;
  be32(ihdr, static_cast<std::uint32_t>(img.width));
  be32(ihdr, static_cast<std::uint32_t>(img.height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit, RGB, deflate, filter 0, no interlace
  chunk("IHDR", ihdr);
  // Raw scanlines, each prefixed with filter type 0 (None). ref: RFC 2083 §6.
  std::string raw;
  const size_t row = static_cast<size_t>(img.width) * 3;
  raw.reserve((row + 1) * img.height);
  for (int y = 0; y < img.height; ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(img.at(0, y)), row);
  }
  uLongf zlen = compressBound(static_cast<uLong>(raw.size()));
  std::string z(zlen, '\0');
  if (compress2(reinterpret_cast<Bytef*>(z.data()), &zlen, reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), 6) != Z_OK)
    throw internal_error("png: zlib compress2 failed");
  z.resize(zlen);
  chunk("IDAT", z);
  chunk("IEND", "");
  return out;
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
  check_options(opt);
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

std::string find_program(const std::string& program) {
  if (program.empty()) return "";
  auto runnable = [](const std::filesystem::path& p) {
    std::error_code ec;
    return std::filesystem::is_regular_file(p, ec) && ::access(p.c_str(), X_OK) == 0;
  };
  if (program.find('/') != std::string::npos) return runnable(program) ? program : "";
  const char* env = std::getenv("PATH");
  const std::string path = env ? env : "/usr/local/bin:/usr/bin:/bin";
  for (std::size_t a = 0; a <= path.size();) {
    std::size_t b = path.find(':', a);
    if (b == std::string::npos) b = path.size();
    const std::filesystem::path dir = b > a ? path.substr(a, b - a) : ".";
    if (runnable(dir / program)) return (dir / program).string();
    a = b + 1;
  }
  return "";
}

void write_video(const std::filesystem::path& path, int width, int height,
                 const std::function<void(long long, Image&)>& frame, const VideoOptions& o) {
  if (!(o.fps > 0 && o.fps <= 240)) throw usage_error("preview: fps ", o.fps, " is outside (0, 240]");
  if (!(o.duration_s > 0 && std::isfinite(o.duration_s)))
    throw usage_error("preview: duration ", o.duration_s, " s must be > 0");
  if (width < 16 || height < 16 || width % 2 || height % 2)
    throw usage_error("preview: size ", width, "x", height, " must be even and >= 16");
  static std::atomic<int> counter{0};
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const std::filesystem::path tmp =
      dir / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  const std::filesystem::path errlog = tmp.string() + ".log";
  const long long frames = static_cast<long long>(std::ceil(o.duration_s * o.fps - 1e-9));

  char dur[64], rate[64], size[64], crf[16];
  std::snprintf(dur, sizeof dur, "%.6f", o.duration_s);
  std::snprintf(rate, sizeof rate, "%.6f", o.fps);
  std::snprintf(size, sizeof size, "%dx%d", width, height);
  std::snprintf(crf, sizeof crf, "%d", o.crf);
  std::vector<std::string> args = {o.ffmpeg, "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                   "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", size, "-r", rate,
                                   "-i", "pipe:0"};
  if (!o.audio_path.empty()) {
    args.insert(args.end(), {"-i", o.audio_path.string(), "-map", "0:v:0", "-map", "1:a:0", "-c:a", "aac",
                             "-b:a", "160k"});
  }
  args.insert(args.end(), {"-c:v", "libx264", "-preset", "veryfast", "-crf", crf, "-pix_fmt", "yuv420p",
                           "-t", dur, "-movflags", "+faststart", "-f", "mp4", tmp.string()});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  int fds[2];
  if (::pipe(fds) != 0) throw output_error(path.string(), ": cannot create a pipe to ffmpeg: ", std::strerror(errno));
  ::fcntl(fds[1], F_SETFD, FD_CLOEXEC);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
  posix_spawn_file_actions_addclose(&fa, fds[0]);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, errlog.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, o.ffmpeg.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(fds[0]);
  auto cleanup = [&] {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    std::filesystem::remove(errlog, ec);
  };
  if (rc != 0) {
    ::close(fds[1]);
    cleanup();
    throw output_error(path.string(), ": cannot run ", o.ffmpeg, ": ", spawn_error_text(rc));
  }
  register_child(pid);  // SIGINT / SIGTERM stop it too (base/progress.h)
  // A dead ffmpeg must not kill us with SIGPIPE: ignore it while writing, restore after.
  struct sigaction ign{}, old{};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  ::sigaction(SIGPIPE, &ign, &old);
  bool write_failed = false;
  std::string failure;
  std::exception_ptr stop;  // an interrupt (or another df::Error) thrown by a frame: rethrown as it is
  try {
    Image img(width, height);
    for (long long k = 0; k < frames && !write_failed; ++k) {
      report_progress("preview", static_cast<double>(k), static_cast<double>(frames));
      frame(k, img);
      const std::uint8_t* p = img.rgb.data();
      size_t left = img.rgb.size();
      while (left > 0) {
        const ssize_t w = ::write(fds[1], p, left);
        if (w < 0) {
          if (errno == EINTR) continue;
          write_failed = true;
          break;
        }
        p += w;
        left -= static_cast<size_t>(w);
      }
    }
    if (!write_failed) report_progress("preview", 1, 1);
  } catch (const Error& e) {
    failure = e.what();
    stop = std::current_exception();
  } catch (const std::exception& e) {
    failure = e.what();
  }
  if (!failure.empty()) ::kill(pid, SIGTERM);  // no half video: ffmpeg stops instead of finishing it
  ::close(fds[1]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  unregister_child(pid);
  ::sigaction(SIGPIPE, &old, nullptr);
  if (!stop && interrupt_signal() != 0) {
    try {
      check_interrupt();
    } catch (const Error&) {
      stop = std::current_exception();
    }
  }
  if (stop) {
    cleanup();
    std::rethrow_exception(stop);
  }
  const bool ok = failure.empty() && !write_failed && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!ok) {
    std::string msg;
    {
      std::ifstream in(errlog);
      std::stringstream ss;
      ss << in.rdbuf();
      msg = ss.str();
    }
    while (!msg.empty() && (msg.back() == '\n' || msg.back() == '\r')) msg.pop_back();
    cleanup();
    if (!failure.empty()) throw output_error(path.string(), ": preview rendering failed: ", failure);
    throw output_error(path.string(), ": ffmpeg failed (status ", WIFEXITED(status) ? WEXITSTATUS(status) : -1,
                       ")", msg.empty() ? "" : ": ", msg);
  }
  std::error_code ec;
  std::filesystem::remove(errlog, ec);
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    cleanup();
    throw output_error(path.string(), ": cannot rename the finished video into place: ", ec.message());
  }
}

void write_preview(const std::filesystem::path& path, const std::function<Pose(double)>& pose_at,
                   const VideoOptions& video, const RenderOptions& render) {
  check_options(render);
  if (!(video.fps > 0 && video.fps <= 240)) throw usage_error("preview: fps ", video.fps, " is outside (0, 240]");
  if (!(video.duration_s > 0 && std::isfinite(video.duration_s)))
    throw usage_error("preview: duration ", video.duration_s, " s must be > 0");
  const long long frames = static_cast<long long>(std::ceil(video.duration_s * video.fps - 1e-9));
  motion::MotionClip clip;
  clip.fps = video.fps;
  clip.frames.reserve(static_cast<size_t>(frames));
  for (long long k = 0; k < frames; ++k) clip.frames.push_back(pose_at(k / video.fps));
  const std::vector<Camera> cams = follow_cameras(clip, render);
  write_video(path, render.width, render.height,
              [&](long long k, Image& img) { render_pose(cams[static_cast<size_t>(k)], clip.frames[static_cast<size_t>(k)], img); },
              video);
}

}  // namespace df::render

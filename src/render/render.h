// Software renderer for previews (docs/DESIGN.md §7 "Preview"): a capsule figure of the SMPL
// skeleton with depth sorting and a floor shadow, a checker-free floor grid, a camera that
// follows the dance and keeps the whole body and the floor around it in view; PNG encoding and
// simple drawing (dots, lines); and
// an MP4 writer that pipes raw RGB frames to ffmpeg (libx264 + the song as an AAC track).
//
//   df::render::RenderOptions opt;                      // 640 x 480
//   auto cams = df::render::follow_cameras(clip, opt);   // one camera per frame of `clip`
//   df::render::Image img(opt.width, opt.height);
//   df::render::render_pose(cams[k], clip.frames[k], img);
//   df::write_file_atomic("frame.png", df::render::encode_png_string(img));
//
// Space: the project's (right-handed, y up, metres, floor at y = 0, the rest pose faces +z).
// The library never prints; errors are df::Error (usage_error for bad arguments, output_error
// when a file cannot be written or ffmpeg fails).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "motion/clip.h"

namespace df::render {

// An 8-bit RGB image, row-major from the top-left, 3 bytes per pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;
  Image() = default;
  Image(int w, int h) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, 0) {}
  std::uint8_t* at(int x, int y) { return rgb.data() + (static_cast<size_t>(y) * width + x) * 3; }
  const std::uint8_t* at(int x, int y) const {
    return rgb.data() + (static_cast<size_t>(y) * width + x) * 3;
  }
};

struct RenderOptions {
  int width = 640;                 // pixels, 16 .. 8192
  int height = 480;                // pixels, 16 .. 8192
  double fov_y_deg = 35.0;         // vertical field of view
  double elevation_deg = 12.0;     // camera pitch above the horizontal, looking down
  double margin = 1.12;            // extra room around the body (1 = tight)
  double follow_sigma_s = 1.0;     // Gaussian smoothing of the followed root path, seconds

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

// A pinhole camera. Screen x grows to the right, y downwards; depth is the distance along the
// view direction (metres).
struct Camera {
  motion::Vec3 eye;
  motion::Vec3 forward, right, up;  // orthonormal
  double focal_px = 0;              // (height / 2) / tan(fov_y / 2)
  int width = 0, height = 0;

  struct Projected {
    double x = 0, y = 0, depth = 0;
  };
  Projected project(const motion::Vec3& p) const;
  // Camera at `target + distance * (direction back and up)`, looking at `target`, from the
  // front of the rest pose (+z side).
  static Camera look_at(const motion::Vec3& target, double distance_m, const RenderOptions& opt);
};

// One camera per frame of `clip`: it looks at the Gaussian-smoothed root path (x, z) at mid
// body height, from a distance that keeps every joint of every frame (plus the body radius and
// the floor under the feet) inside the image. Throws usage_error for bad options or an empty
// clip.
std::vector<Camera> follow_cameras(const motion::MotionClip& clip, const RenderOptions& opt);
// A fixed camera framing one pose (key-pose thumbnails).
Camera pose_camera(const motion::Pose& pose, const RenderOptions& opt);

// Draws the floor (grid lines every 0.5 m, fading with distance), the figure's shadow and the
// figure (capsules between the joints and a head sphere, painter-sorted by depth, left limbs
// blue, right limbs red) into `img`, which must have the camera's size.
void render_pose(const Camera& camera, const motion::Pose& pose, Image& img);

// PNG (8-bit RGB, filter 0, zlib's deflate; chunk CRCs: base/crc32.h). ref: RFC 2083 (PNG 1.2), RFC 1950 (zlib).
std::string encode_png_string(const Image& img);

// Drawing on an Image (the retargeting pictures of data/preview.h); pixels outside are skipped.
using Rgb8 = std::array<std::uint8_t, 3>;
void fill(Image& img, Rgb8 c);
void put_pixel(Image& img, int x, int y, Rgb8 c);
void draw_dot(Image& img, int x, int y, int radius, Rgb8 c);
// A line of dots of radius 1 (3 px wide).
void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb8 c);

// The key poses side by side, at most `max_poses` of them chosen evenly over the list (all when
// there are fewer), `per_row` per row, each thumb_w x thumb_h with its own camera. Throws
// usage_error for no poses or bad sizes.
Image key_pose_strip(const std::vector<motion::Pose>& poses, int thumb_w = 160, int thumb_h = 200,
                     int max_poses = 24, int per_row = 8);

struct VideoOptions {
  double fps = 30.0;                  // frames per second of the video, (0, 240]
  std::filesystem::path audio_path;   // the song, muxed as AAC; empty: no audio track
  double duration_s = 0;              // the video's duration (frames: ceil(duration * fps))
  std::string ffmpeg = "ffmpeg";      // looked up on the PATH when it has no '/'
  int crf = 23;                       // libx264 quality

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

// The path of `program` (looked up on the PATH when it has no '/'), or "" when there is no
// executable file of that name: write_video's ffmpeg, checked before any work.
std::string find_program(const std::string& program);

// Renders `frame(k, img)` for k = 0 .. ceil(duration * fps) - 1 into an MP4 (H.264 yuv420p +
// AAC), ffmpeg spawned with posix_spawn (no shell) and fed raw RGB frames through a pipe. The
// file is written to a temp file beside `path` and renamed when ffmpeg succeeded; on any failure
// nothing is left at `path` and output_error names the file and ffmpeg's message. Reports
// progress ("preview", base/progress.h); an interrupt stops ffmpeg, removes the temp file and is
// rethrown as it is.
void write_video(const std::filesystem::path& path, int width, int height,
                 const std::function<void(long long frame, Image& img)>& frame,
                 const VideoOptions& options);

// A preview of a dance: `pose_at(t)` sampled at opt.fps over [0, duration], a follow camera,
// rendered with render_pose, written with write_video.
void write_preview(const std::filesystem::path& path,
                   const std::function<motion::Pose(double time_s)>& pose_at,
                   const VideoOptions& video, const RenderOptions& render = {});

}  // namespace df::render

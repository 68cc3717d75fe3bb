#include "data/preview.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "base/error.h"
#include "base/file.h"

namespace df::data {

namespace {

using motion::Vec3;

std::uint32_t crc32(const std::string& bytes, size_t from) {
  // ref: PNG spec Annex D (CRC-32, polynomial 0xEDB88320).
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (size_t i = from; i < bytes.size(); ++i) c = table[(c ^ static_cast<unsigned char>(bytes[i])) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void put_be32(std::string& s, std::uint32_t v) {
  for (int i = 3; i >= 0; --i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

void chunk(std::string& out, const char* type, const std::string& data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  const size_t start = out.size();
  out.append(type, 4);
  out.append(data);
  put_be32(out, crc32(out, start));
}

struct Image {
  int w, h;
  std::vector<std::uint8_t> rgb;
  Image(int w_, int h_) : w(w_), h(h_), rgb(static_cast<size_t>(3) * w_ * h_, 24) {}
  void px(int x, int y, std::array<std::uint8_t, 3> c) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    const size_t i = 3 * (static_cast<size_t>(y) * w + x);
    rgb[i] = c[0], rgb[i + 1] = c[1], rgb[i + 2] = c[2];
  }
  void dot(int x, int y, int r, std::array<std::uint8_t, 3> c) {
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx)
        if (dx * dx + dy * dy <= r * r) px(x + dx, y + dy, c);
  }
  void line(double x0, double y0, double x1, double y1, std::array<std::uint8_t, 3> c) {
    const int n = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int i = 0; i <= n; ++i) {
      const double a = static_cast<double>(i) / n;
      dot(static_cast<int>(std::lround(x0 + (x1 - x0) * a)), static_cast<int>(std::lround(y0 + (y1 - y0) * a)), 1, c);
    }
  }
};

constexpr std::array<std::uint8_t, 3> kLeft{80, 140, 255}, kRight{255, 80, 80}, kCentre{90, 220, 90},
    kWhite{235, 235, 235}, kFrame{70, 70, 70};

}  // namespace

std::string encode_png_rgb(int width, int height, const std::vector<std::uint8_t>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != static_cast<size_t>(3) * width * height) {
    throw usage_error("encode_png_rgb: image size does not match the pixel buffer");
  }
  std::string out("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  put_be32(ihdr, static_cast<std::uint32_t>(width));
  put_be32(ihdr, static_cast<std::uint32_t>(height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB, deflate, filter 0, no interlace
  chunk(out, "IHDR", ihdr);
  // Raw scanlines with filter byte 0.
  std::string raw;
  raw.reserve(static_cast<size_t>(height) * (3 * width + 1));
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);
    raw.append(reinterpret_cast<const char*>(rgb.data()) + static_cast<size_t>(y) * 3 * width, 3 * width);
  }
  std::string z("\x78\x01", 2);  // zlib header: deflate, 32K window, no dictionary
  for (size_t pos = 0; pos < raw.size() || pos == 0;) {
    const size_t len = std::min<size_t>(65535, raw.size() - pos);
    const bool last = pos + len >= raw.size();
    z.push_back(last ? 1 : 0);  // BFINAL, BTYPE = 00 (stored)
    z.push_back(static_cast<char>(len & 0xFF));
    z.push_back(static_cast<char>(len >> 8));
    z.push_back(static_cast<char>(~len & 0xFF));
    z.push_back(static_cast<char>((~len >> 8) & 0xFF));
    z.append(raw, pos, len);
    pos += len;
    if (last) break;
  }
  // Adler-32 (RFC 1950 §8.2).
  std::uint32_t a = 1, b = 0;
  for (unsigned char c : raw) {
    a = (a + c) % 65521;
    b = (b + a) % 65521;
  }
  put_be32(z, (b << 16) | a);
  chunk(out, "IDAT", z);
  chunk(out, "IEND", "");
  return out;
}

void write_retarget_preview(const std::filesystem::path& png, const DwmSequence& seq,
                            const RetargetResult& result, const std::vector<int>& frames_in,
                            int panel_px) {
  const motion::Skeleton& sk = motion::smpl_skeleton();
  const int n = std::max<int>(1, static_cast<int>(frames_in.size()));
  Image img(n * panel_px, 3 * panel_px);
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
        img.px(c * panel_px + i, row * panel_px, kFrame);
        img.px(c * panel_px, row * panel_px + i, kFrame);
      }
    }
    std::array<Vec3, kDwmJoints> obs;
    for (int j = 0; j < kDwmJoints; ++j) obs[j] = seq.positions_cm[f][j] * 0.01;
    // Upstream chains (data/README.md), side A = right, B = left.
    using namespace dwm;
    const Vec3 head_c = (obs[kHeadLeft] + obs[kHeadRight]) * 0.5;
    const Vec3 sh_mid = (obs[kLShoulder] + obs[kRShoulder]) * 0.5;
    struct Seg { Vec3 a, b; std::array<std::uint8_t, 3> col; };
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
      img.line(x0, y0, x1, y1, s.col);
    }
    for (int j = 0; j < kDwmJoints; ++j) {
      const bool right = (j >= 3 && j <= 11) || j == kRHandMarker || j == kHeadRight;
      const bool leftp = (j >= 12 && j <= 20) || j == kLForearmMarker || j == kHeadLeft;
      const auto col = right ? kRight : leftp ? kLeft : kCentre;
      const int r = (j == kRToe || j == kLToe) ? 4 : 2;
      const auto [x, y] = project(obs[j], 0, false);
      img.dot(static_cast<int>(x), static_cast<int>(y), r, col);
      const auto [xs, ys] = project(obs[j], 2, true);
      img.dot(static_cast<int>(xs), static_cast<int>(ys), r, kWhite);
    }
    // The retargeted skeleton, rows 2 and 3.
    for (int j = 1; j < motion::kNumJoints; ++j) {
      const std::string_view name = sk.names[j];
      const auto col = name.rfind("L_", 0) == 0 ? kLeft : name.rfind("R_", 0) == 0 ? kRight : kCentre;
      const Vec3 a = w.positions_m[sk.parents[j]], b = w.positions_m[j];
      for (int row : {1, 2}) {
        const auto [x0, y0] = project(a, row, row == 2);
        const auto [x1, y1] = project(b, row, row == 2);
        img.line(x0, y0, x1, y1, col);
      }
      if (name == "L_Foot" || name == "R_Foot") {
        const auto [x, y] = project(b, 1, false);
        img.dot(static_cast<int>(x), static_cast<int>(y), 4, col);
      }
    }
  }
  write_file_atomic(png, encode_png_rgb(img.w, img.h, img.rgb));
}

}  // namespace df::data

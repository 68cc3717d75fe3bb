#include "render/render.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>

#include "base/crc32.h"
#include "base/error.h"
#include "base/file.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace df::render {
namespace {

using motion::Pose;
using motion::Vec3;

Pose standing(double x = 0, double z = 0) {
  Pose p;
  p.root_translation_m = {x, 0.95, z};
  return p;
}

bool is_figure(const std::uint8_t* px) {
  // Figure colours: saturated blue / red limbs or the bright torso; the floor and sky are grey.
  const int r = px[0], g = px[1], b = px[2];
  return std::max({std::abs(r - g), std::abs(g - b), std::abs(r - b)}) > 40 || (r > 200 && g > 190);
}

int count_figure(const Image& img) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += is_figure(img.at(x, y));
  return n;
}

// Decodes our own PNG: checks the signature and chunk CRCs, inflates with zlib, returns RGB.
Image decode_png(const std::string& s) {
  Image out;
  EXPECT_EQ(s.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t pos = 8;
  std::string z;
  auto be32 = [&](size_t at) {
    return (std::uint32_t(std::uint8_t(s[at])) << 24) | (std::uint32_t(std::uint8_t(s[at + 1])) << 16) |
           (std::uint32_t(std::uint8_t(s[at + 2])) << 8) | std::uint32_t(std::uint8_t(s[at + 3]));
  };
  while (pos + 12 <= s.size()) {
    const std::uint32_t len = be32(pos);
    const std::string type = s.substr(pos + 4, 4);
    const std::uint32_t crc = be32(pos + 8 + len);
    EXPECT_EQ(crc, df::crc32(reinterpret_cast<const std::uint8_t*>(s.data() + pos + 4), len + 4)) << type;
    if (type == "IHDR") {
      out.width = static_cast<int>(be32(pos + 8));
      out.height = static_cast<int>(be32(pos + 12));
    } else if (type == "IDAT") {
      z += s.substr(pos + 8, len);
    }
    pos += 12 + len;
  }
  EXPECT_EQ(pos, s.size());
  const size_t row_bytes = static_cast<size_t>(out.width) * 3 + 1;
  std::string raw(row_bytes * out.height, '\0');
  uLongf raw_len = static_cast<uLongf>(raw.size());
  EXPECT_EQ(uncompress(reinterpret_cast<Bytef*>(raw.data()), &raw_len, reinterpret_cast<const Bytef*>(z.data()),
                       static_cast<uLong>(z.size())),
            Z_OK);  // zlib checks the Adler-32
  raw.resize(raw_len);
  out.rgb.resize(static_cast<size_t>(out.width) * out.height * 3);
  const size_t row = static_cast<size_t>(out.width) * 3;
  EXPECT_EQ(raw.size(), (row + 1) * out.height);
  for (int y = 0; y < out.height; ++y) {
    EXPECT_EQ(raw[y * (row + 1)], '\0');
    std::memcpy(out.rgb.data() + y * row, raw.data() + y * (row + 1) + 1, row);
  }
  return out;
}

TEST(Png, ChunkCrc32MatchesTheKnownCheckValue) {
  const char* s = "123456789";  // ref: the CRC-32/ISO-HDLC check value
  EXPECT_EQ(df::crc32(reinterpret_cast<const std::uint8_t*>(s), 9), 0xCBF43926u);
}

TEST(Png, RoundTripsPixels) {
  Image img(300, 200);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      img.at(x, y)[0] = static_cast<std::uint8_t>(x);
      img.at(x, y)[1] = static_cast<std::uint8_t>(y);
      img.at(x, y)[2] = static_cast<std::uint8_t>(x ^ y);
    }
  const Image back = decode_png(encode_png_string(img));
  EXPECT_EQ(back.width, 300);
  EXPECT_EQ(back.height, 200);
  EXPECT_EQ(back.rgb, img.rgb);
}

TEST(Png, FfmpegDecodesIt) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "ffmpeg is not installed";
  test::TempDir dir;
  Image img(64, 32);
  for (int i = 0; i < 64 * 32; ++i) img.rgb[i * 3] = 200;
  write_file_atomic(dir / "a.png", encode_png_string(img));
  const auto r = test::run_program({"ffmpeg", "-v", "error", "-i", (dir / "a.png").string(), "-f", "rawvideo",
                                    "-pix_fmt", "rgb24", (dir / "a.rgb").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string raw = test::read_text(dir / "a.rgb");
  ASSERT_EQ(raw.size(), img.rgb.size());
  EXPECT_EQ(std::memcmp(raw.data(), img.rgb.data(), raw.size()), 0);
}

TEST(Render, StandingFigureIsCentredAndTheFloorIsVisible) {
  RenderOptions opt;
  Image img(opt.width, opt.height);
  const Pose p = standing();
  render_pose(pose_camera(p, opt), p, img);
  int n = 0;
  double cx = 0, cy = 0;
  int top = img.height, bottom = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (is_figure(img.at(x, y))) {
        ++n;
        cx += x;
        cy += y;
        top = std::min(top, y);
        bottom = std::max(bottom, y);
      }
  ASSERT_GT(n, 3000);
  cx /= n;
  EXPECT_NEAR(cx, img.width / 2.0, img.width * 0.08);
  EXPECT_GT(top, 0);                 // the head is inside the image
  EXPECT_LT(bottom, img.height - 1);  // and the feet
  EXPECT_GT(bottom - top, img.height * 0.5);  // and it is big enough to see
  // The bottom rows show the floor (lighter grey) and the top rows the darker sky.
  const std::uint8_t* floor = img.at(5, img.height - 3);
  const std::uint8_t* sky = img.at(5, 2);
  EXPECT_GT(floor[0], sky[0] + 40);
}

TEST(Render, LeftLimbsAreBlueAndRightRed) {
  // The figure faces the camera (+z), so its left side is on the image's right.
  RenderOptions opt;
  Image img(opt.width, opt.height);
  const Pose p = standing();
  render_pose(pose_camera(p, opt), p, img);
  int blue_right = 0, blue_left = 0, red_left = 0, red_right = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const auto* px = img.at(x, y);
      const bool blue = px[2] > px[0] + 60, red = px[0] > px[2] + 60;
      (x > img.width / 2 ? blue_right : blue_left) += blue;
      (x > img.width / 2 ? red_right : red_left) += red;
    }
  EXPECT_GT(blue_right, 10 * (blue_left + 1));
  EXPECT_GT(red_left, 10 * (red_right + 1));
}

TEST(Render, NearerBonesAreDrawnOverFartherOnes) {
  // The left arm stretched towards the camera in front of the chest: the blue arm must cover
  // the chest's pixels, whatever order the bones come in.
  RenderOptions opt;
  Image img(opt.width, opt.height);
  Pose p = standing();
  const int l_shoulder = *motion::smpl_skeleton().find("L_Shoulder");
  // Rotate the left arm (which points along +x) to point along +z (towards the camera) and
  // inwards: about y by -90 deg.
  p.local_rotations[l_shoulder] = motion::from_axis_angle(Vec3{0, 1, 0}, -1.9);
  const Camera cam = pose_camera(standing(), opt);
  render_pose(cam, p, img);
  const auto sk = motion::forward_kinematics(motion::smpl_skeleton(), p);
  const int l_elbow = *motion::smpl_skeleton().find("L_Elbow");
  const auto e = cam.project(sk.positions_m[l_elbow]);
  const auto* px = img.at(static_cast<int>(e.x), static_cast<int>(e.y));
  EXPECT_GT(px[2], px[0] + 60) << "elbow pixel " << int(px[0]) << "," << int(px[1]) << "," << int(px[2]);
}

TEST(Render, FollowCameraKeepsAWanderingDancerInView) {
  motion::MotionClip clip;
  clip.fps = 30;
  for (int k = 0; k < 300; ++k) {
    const double t = k / 30.0;
    clip.frames.push_back(standing(1.5 * std::sin(t), 1.0 * std::cos(0.7 * t)));
  }
  RenderOptions opt;
  const auto cams = follow_cameras(clip, opt);
  ASSERT_EQ(cams.size(), clip.frames.size());
  for (size_t k = 0; k < clip.frames.size(); k += 7) {
    const auto j = motion::forward_kinematics(motion::smpl_skeleton(), clip.frames[k]).positions_m;
    for (const Vec3& q : j) {
      for (const Vec3& pt : {q, Vec3{q.x, 0, q.z}}) {
        const auto s = cams[k].project(pt);
        ASSERT_GT(s.depth, 0);
        EXPECT_GE(s.x, 0);
        EXPECT_LT(s.x, opt.width);
        EXPECT_GE(s.y, 0);
        EXPECT_LT(s.y, opt.height);
      }
    }
  }
  Image img(opt.width, opt.height);
  render_pose(cams[100], clip.frames[100], img);
  EXPECT_GT(count_figure(img), 1500);
}

TEST(Render, BadSizesAreRefused) {
  RenderOptions opt;
  opt.width = 4;
  EXPECT_THROW(pose_camera(standing(), opt), Error);
  Image wrong(10, 10);
  EXPECT_THROW(render_pose(pose_camera(standing(), RenderOptions{}), standing(), wrong), Error);
  EXPECT_THROW(key_pose_strip({}), Error);
}

TEST(Render, KeyPoseStripHasOneThumbnailPerPose) {
  std::vector<Pose> poses(5, standing());
  const Image s = key_pose_strip(poses, 100, 120, 24, 8);
  EXPECT_EQ(s.width, 500);
  EXPECT_EQ(s.height, 120);
  for (int i = 0; i < 5; ++i) {
    int n = 0;
    for (int y = 0; y < 120; ++y)
      for (int x = i * 100; x < (i + 1) * 100; ++x) n += is_figure(s.at(x, y));
    EXPECT_GT(n, 200) << "thumbnail " << i;
  }
  const Image many = key_pose_strip(std::vector<Pose>(50, standing()), 40, 50, 24, 8);
  EXPECT_EQ(many.width, 8 * 40);
  EXPECT_EQ(many.height, 3 * 50);
}

TEST(Video, WritesAnMp4WithTheAudioTrackAndDuration) {
  if (!test::have_program("ffmpeg") || !test::have_program("ffprobe")) GTEST_SKIP() << "needs ffmpeg";
  test::TempDir dir;
  const auto song = dir / "tone.wav";
  auto r = test::run_program({"ffmpeg", "-v", "error", "-f", "lavfi", "-i", "sine=frequency=440:duration=2.5",
                              song.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  VideoOptions vo;
  vo.fps = 30;
  vo.duration_s = 2.5;
  vo.audio_path = song;
  RenderOptions ro;
  ro.width = 160;
  ro.height = 120;
  write_preview(dir / "p.mp4", [](double t) { return standing(0.3 * std::sin(t), 0); }, vo, ro);
  r = test::run_program({"ffprobe", "-v", "error", "-show_entries", "stream=codec_type,codec_name:format=duration",
                         "-of", "default=nw=1", (dir / "p.mp4").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("codec_name=h264"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("codec_type=audio"), std::string::npos) << r.out;
  const auto d = r.out.find("duration=");
  ASSERT_NE(d, std::string::npos);
  EXPECT_NEAR(std::stod(r.out.substr(d + 9)), 2.5, 0.1);
  EXPECT_EQ(dir.files().size(), 2u);  // the song and the video: no temp files left
}

TEST(Video, FfmpegFailureLeavesNoFile) {
  if (!test::have_program("ffmpeg")) GTEST_SKIP() << "needs ffmpeg";
  test::TempDir dir;
  VideoOptions vo;
  vo.duration_s = 1;
  vo.audio_path = dir / "missing.wav";  // ffmpeg cannot open it
  RenderOptions ro;
  ro.width = 64;
  ro.height = 48;
  try {
    write_preview(dir / "p.mp4", [](double) { return standing(); }, vo, ro);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kOutput);
    EXPECT_NE(std::string(e.what()).find("p.mp4"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(dir.files().empty());
  vo.audio_path.clear();
  vo.ffmpeg = "/nonexistent/ffmpeg";
  EXPECT_THROW(write_preview(dir / "q.mp4", [](double) { return standing(); }, vo, ro), Error);
  EXPECT_TRUE(dir.files().empty());
}

}  // namespace
}  // namespace df::render

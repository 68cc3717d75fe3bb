// The MP4 writer (ffmpeg through a pipe) and the dance preview built on it.
#include "render/render.h"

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

std::string spawn_error_text(int err) { return std::strerror(err); }

// ffmpeg's command line: raw RGB frames on stdin (and the song), H.264 yuv420p + AAC into `out`.
std::vector<std::string> ffmpeg_args(const VideoOptions& o, int width, int height, const std::filesystem::path& out) {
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
                           "-t", dur, "-movflags", "+faststart", "-f", "mp4", out.string()});
  return args;
}

// What ffmpeg wrote to its error log, without the trailing line ends ("" when there is none).
std::string ffmpeg_message(const std::filesystem::path& errlog) {
  std::ifstream in(errlog);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string msg = ss.str();
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == '\r')) msg.pop_back();
  return msg;
}

// Writes all n bytes to fd (retrying on EINTR); false when the reader is gone or a write fails.
bool write_all(int fd, const std::uint8_t* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

}  // namespace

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
  o.validate();
  if (width < 16 || height < 16 || width % 2 || height % 2)
    throw usage_error("preview: size ", width, "x", height, " must be even and >= 16");
  static std::atomic<int> counter{0};
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const std::filesystem::path tmp =
      dir / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  const std::filesystem::path errlog = tmp.string() + ".log";
  const long long frames = static_cast<long long>(std::ceil(o.duration_s * o.fps - 1e-9));

  std::vector<std::string> args = ffmpeg_args(o, width, height, tmp);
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
      write_failed = !write_all(fds[1], img.rgb.data(), img.rgb.size());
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
    const std::string msg = ffmpeg_message(errlog);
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

void write_preview(const std::filesystem::path& path, const std::function<motion::Pose(double)>& pose_at,
                   const VideoOptions& video, const RenderOptions& render) {
  render.validate();
  video.validate();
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

void VideoOptions::validate() const {
  if (!(fps > 0 && fps <= 240)) throw usage_error("video options: fps ", fps, " is outside (0, 240]");
  if (!(duration_s > 0 && std::isfinite(duration_s)))
    throw usage_error("video options: duration_s ", duration_s, " must be finite and > 0");
  if (ffmpeg.empty()) throw usage_error("video options: ffmpeg (the program) must not be empty");
  // libx264's constant rate factor scale for 8-bit video. ref: FFmpeg's libx264 docs (-crf).
  if (crf < 0 || crf > 51) throw usage_error("video options: crf ", crf, " is outside [0, 51]");
}

}  // namespace df::render

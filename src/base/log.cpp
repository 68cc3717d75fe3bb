#include "base/log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <mutex>

namespace df {

namespace {
std::mutex g_mutex;
std::mutex g_silence_mutex;
int g_silenced = 0;       // live StderrSilencers
int g_saved_fd = -1;      // the original stderr while silenced
std::size_t g_status_width = 0;

LogCallback& callback() {
  static LogCallback cb = [](LogLevel level, const std::string& msg) {
    if (level < LogLevel::kWarn) return;
    std::string line = std::string(level == LogLevel::kWarn ? "warning" : "error") + ": " + msg + "\n";
    std::size_t status = 0;
    {
      std::lock_guard<std::mutex> lock(g_silence_mutex);
      status = g_status_width;
    }
    if (status > 0) line = "\r" + std::string(status, ' ') + "\r" + line;
    write_stderr(line);
  };
  return cb;
}
}  // namespace

StderrSilencer::StderrSilencer() {
  std::lock_guard<std::mutex> lock(g_silence_mutex);
  if (g_silenced++ > 0) return;
  std::fflush(stderr);
  const int null_fd = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  g_saved_fd = ::fcntl(2, F_DUPFD_CLOEXEC, 3);
  if (null_fd < 0 || g_saved_fd < 0) {
    if (null_fd >= 0) ::close(null_fd);
    if (g_saved_fd >= 0) ::close(g_saved_fd);
    g_saved_fd = -1;
    return;
  }
  ::dup2(null_fd, 2);
  ::close(null_fd);
}

StderrSilencer::~StderrSilencer() {
  std::lock_guard<std::mutex> lock(g_silence_mutex);
  if (--g_silenced > 0 || g_saved_fd < 0) return;
  std::fflush(stderr);
  ::dup2(g_saved_fd, 2);
  ::close(g_saved_fd);
  g_saved_fd = -1;
}

void set_status_line_width(std::size_t width) {
  std::lock_guard<std::mutex> lock(g_silence_mutex);
  g_status_width = width;
}

void write_stderr(const std::string& text) {
  std::lock_guard<std::mutex> lock(g_silence_mutex);
  std::fflush(stderr);
  const int fd = g_saved_fd >= 0 ? g_saved_fd : 2;
  for (size_t off = 0; off < text.size();) {
    const ssize_t w = ::write(fd, text.data() + off, text.size() - off);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) break;
    off += static_cast<size_t>(w);
  }
}

void set_log_callback(LogCallback cb) {
  std::lock_guard<std::mutex> lock(g_mutex);
  callback() = std::move(cb);
}

void log_message(LogLevel level, const std::string& msg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (callback()) callback()(level, msg);
}

}  // namespace df

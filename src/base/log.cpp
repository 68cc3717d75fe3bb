#include "base/log.h"

#include <cstdio>
#include <mutex>

namespace df {

namespace {
std::mutex g_mutex;
LogCallback& callback() {
  static LogCallback cb = [](LogLevel level, const std::string& msg) {
    if (level < LogLevel::kWarn) return;
    std::fprintf(stderr, "%s: %s\n", level == LogLevel::kWarn ? "warning" : "error", msg.c_str());
  };
  return cb;
}
}  // namespace

void set_log_callback(LogCallback cb) {
  std::lock_guard<std::mutex> lock(g_mutex);
  callback() = std::move(cb);
}

void log_message(LogLevel level, const std::string& msg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (callback()) callback()(level, msg);
}

}  // namespace df

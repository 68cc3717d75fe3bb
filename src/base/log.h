// Logging through a settable callback: the library never prints by itself (whisper.cpp style).
#pragma once

#include <cstddef>
#include <functional>
#include <string>

#include "base/error.h"

namespace df {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

using LogCallback = std::function<void(LogLevel, const std::string&)>;

// Replaces the callback (the default drops everything below kWarn and writes the rest to stderr).
void set_log_callback(LogCallback cb);
void log_message(LogLevel level, const std::string& msg);

// While one is alive, file descriptor 2 goes to /dev/null: for third-party decoders that print
// on stderr by themselves (libsndfile's mpg123). Nestable and usable from several threads (the
// first one silences, the last one restores). Log messages and the progress line
// (base/progress.h) still reach the terminal: they go through write_stderr.
class StderrSilencer {
 public:
  StderrSilencer();
  ~StderrSilencer();
  StderrSilencer(const StderrSilencer&) = delete;
  StderrSilencer& operator=(const StderrSilencer&) = delete;
};
// Writes the text to the original stderr (even while a StderrSilencer is alive).
void write_stderr(const std::string& text);
// The width of a status line (base/progress.h ProgressLine) now shown on stderr, 0 for none:
// the default log callback clears it before it writes a message.
void set_status_line_width(std::size_t width);

template <typename... Args>
void log_warn(const Args&... args) { log_message(LogLevel::kWarn, detail::concat(args...)); }
template <typename... Args>
void log_info(const Args&... args) { log_message(LogLevel::kInfo, detail::concat(args...)); }

}  // namespace df

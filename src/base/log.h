// Logging through a settable callback: the library never prints by itself (whisper.cpp style).
#pragma once

#include <functional>
#include <string>

#include "base/error.h"

namespace df {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

using LogCallback = std::function<void(LogLevel, const std::string&)>;

// Replaces the callback (the default drops everything below kWarn and writes the rest to stderr).
void set_log_callback(LogCallback cb);
void log_message(LogLevel level, const std::string& msg);

template <typename... Args>
void log_warn(const Args&... args) { log_message(LogLevel::kWarn, detail::concat(args...)); }
template <typename... Args>
void log_info(const Args&... args) { log_message(LogLevel::kInfo, detail::concat(args...)); }

}  // namespace df

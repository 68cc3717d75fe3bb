// The one exception type of the project. Every stage throws it for bad input or bad
// configuration; the CLI catches it at main and maps the kind to an exit code.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace df {

// Exit codes of the CLI, one per cause (docs/CLI.md).
enum class ErrorKind : int {
  kUsage = 1,   // bad command line
  kInput = 2,   // unreadable, malformed or unsupported input file
  kModel = 3,   // missing, wrong or truncated model / checkpoint
  kOutput = 4,  // cannot write the output
  kInternal = 5, // a bug: an invariant did not hold
  kInterrupted = 130  // stopped by SIGINT / SIGTERM (base/progress.h); the CLI exits 128 + signal
};

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  ErrorKind kind() const { return kind_; }
  int exit_code() const { return static_cast<int>(kind_); }

 private:
  ErrorKind kind_;
};

namespace detail {
template <typename... Args>
std::string concat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}
}  // namespace detail

// input_error("file.wav", ": cannot decode: ", reason) -> Error(kInput, "file.wav: cannot decode: ...")
template <typename... Args>
Error input_error(const Args&... args) {
  return Error(ErrorKind::kInput, detail::concat(args...));
}
template <typename... Args>
Error usage_error(const Args&... args) {
  return Error(ErrorKind::kUsage, detail::concat(args...));
}
template <typename... Args>
Error model_error(const Args&... args) {
  return Error(ErrorKind::kModel, detail::concat(args...));
}
template <typename... Args>
Error output_error(const Args&... args) {
  return Error(ErrorKind::kOutput, detail::concat(args...));
}
template <typename... Args>
Error internal_error(const Args&... args) {
  return Error(ErrorKind::kInternal, detail::concat(args...));
}

}  // namespace df

#include "base/progress.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>

#include "base/error.h"
#include "base/log.h"

namespace df {

namespace {

std::mutex g_progress_mutex;
ProgressCallback& progress_callback() {
  static ProgressCallback cb;
  return cb;
}

volatile sig_atomic_t g_signal = 0;
constexpr int kMaxChildren = 16;
std::atomic<pid_t> g_children[kMaxChildren];

extern "C" void on_interrupt(int sig) {
  if (g_signal != 0) {
    // A second signal: stop now, with the shell's code for it.
    for (auto& c : g_children) {
      const pid_t p = c.load();
      if (p > 0) ::kill(p, SIGKILL);
    }
    ::_exit(128 + sig);
  }
  g_signal = sig;
  for (auto& c : g_children) {
    const pid_t p = c.load();
    if (p > 0) ::kill(p, SIGTERM);
  }
}

}  // namespace

ProgressCallback set_progress_callback(ProgressCallback cb) {
  std::lock_guard<std::mutex> lock(g_progress_mutex);
  ProgressCallback old = std::move(progress_callback());
  progress_callback() = std::move(cb);
  return old;
}

void report_progress(std::string_view stage, double done, double total) {
  {
    std::lock_guard<std::mutex> lock(g_progress_mutex);
    if (progress_callback()) progress_callback()(stage, done, total);
  }
  check_interrupt();
}

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_interrupt;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocked write or wait returns EINTR and the loop checks
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

int interrupt_signal() { return g_signal; }

void check_interrupt() {
  const int sig = g_signal;
  if (sig != 0)
    throw Error(ErrorKind::kInterrupted,
                detail::concat("interrupted (", sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal",
                               "): stopped; no output was written"));
}

void register_child(pid_t pid) {
  for (auto& c : g_children) {
    pid_t empty = 0;
    if (c.compare_exchange_strong(empty, pid)) break;
  }
  if (g_signal != 0) ::kill(pid, SIGTERM);  // the signal came while it was starting
}

void unregister_child(pid_t pid) {
  for (auto& c : g_children) {
    pid_t p = pid;
    if (c.compare_exchange_strong(p, 0)) break;
  }
}

// ---- ProgressLine ----

bool ProgressLine::wanted(bool quiet) { return !quiet && ::isatty(2); }

ProgressLine::ProgressLine(bool enabled, double delay_s)
    : enabled_(enabled), delay_s_(delay_s), start_(Clock::now()), stage_start_(start_), last_print_(start_) {
  if (enabled_) previous_ = set_progress_callback([this](std::string_view s, double d, double t) { update(s, d, t); });
}

ProgressLine::~ProgressLine() {
  if (!enabled_) return;
  set_progress_callback(std::move(previous_));
  if (shown_) write_stderr("\r" + std::string(width_, ' ') + "\r");
  set_status_line_width(0);
}

std::string ProgressLine::duration_text(double s) {
  char buf[64];
  if (!(s >= 0) || !std::isfinite(s)) return "?";
  const long long t = std::llround(s);
  if (t < 60)
    std::snprintf(buf, sizeof buf, "%lld s", t);
  else if (t < 3600)
    std::snprintf(buf, sizeof buf, "%lld min %02lld s", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lld h %02lld min", t / 3600, (t % 3600) / 60);
  return buf;
}

std::string ProgressLine::line_text(std::string_view stage, double fraction, double elapsed_s) {
  std::string line(stage);
  if (fraction >= 0) {
    char pct[16];
    std::snprintf(pct, sizeof pct, " %3d%%", static_cast<int>(std::floor(std::clamp(fraction, 0.0, 1.0) * 100)));
    line += pct;
    if (fraction > 0.02 && fraction < 1 && elapsed_s > 0.5)
      line += "  ETA " + duration_text(elapsed_s / fraction * (1 - fraction));
  } else {
    line += "  " + duration_text(elapsed_s);
  }
  return line;
}

// Called with g_progress_mutex held.
void ProgressLine::update(std::string_view stage, double done, double total) {
  const auto now = Clock::now();
  const bool new_stage = stage != stage_;
  if (new_stage) {
    stage_ = std::string(stage);
    stage_start_ = now;
  }
  if (total > 0 && done >= total) {  // the stage is done: clear its line (what comes next prints cleanly)
    if (shown_) write_stderr("\r" + std::string(width_, ' ') + "\r");
    set_status_line_width(0);
    shown_ = false;
    return;
  }
  const double since_start = std::chrono::duration<double>(now - start_).count();
  const double since_print = std::chrono::duration<double>(now - last_print_).count();
  // A new stage is shown at once: a stage without a fraction reports only when it starts.
  if (since_start < delay_s_ || (shown_ && since_print < 0.2 && !new_stage)) return;
  last_print_ = now;
  const double fraction = total > 0 ? done / total : -1;
  const std::string text = line_text(stage, fraction, std::chrono::duration<double>(now - stage_start_).count());
  std::string out = "\r" + text;
  if (text.size() < width_) out += std::string(width_ - text.size(), ' ');
  width_ = std::max(width_, text.size());
  write_stderr(out);
  set_status_line_width(width_);
  shown_ = true;
}

}  // namespace df

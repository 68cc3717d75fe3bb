// Progress of long work, and stopping it on SIGINT / SIGTERM.
//
// The stages call report_progress(stage, done, total) from their loops (a few hundred times a
// run at most: they may call it often, it is throttled); what happens with it is up to the
// program: by default nothing. The CLI installs a ProgressLine, which prints one line on
// stderr ("preview  45%  ETA 1 min 10 s"), rewritten in place, once work has taken longer than
// a second and a half, and only when stderr is a terminal; at most 5 times a second, but a new
// stage at once.
//
// Every report_progress is also a point where an interrupted run stops: after
// install_interrupt_handlers(), SIGINT / SIGTERM set a flag (and send SIGTERM to the child
// processes registered with register_child, e.g. ffmpeg), and the next report_progress or
// check_interrupt throws df::Error of kind kInterrupted, so the stack unwinds: staging folders
// and temporary files are removed by their owners' destructors. A second signal ends the
// process at once.
//
//   df::ProgressLine line(df::ProgressLine::wanted(quiet));  // prints only on a terminal
//   for (size_t i = 0; i < n; ++i) { work(i); df::report_progress("decode", i + 1, n); }
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <string>
#include <string_view>

namespace df {

// done / total in any unit; total <= 0: no fraction known (the stage is only named); done >=
// total > 0: the stage is finished (the line is cleared).
using ProgressCallback = std::function<void(std::string_view stage, double done, double total)>;

// Replaces the callback (empty: none). Returns the previous one.
ProgressCallback set_progress_callback(ProgressCallback cb);
// Calls the callback (when set) and check_interrupt().
void report_progress(std::string_view stage, double done, double total);

// ---- Interrupts ----

// SIGINT / SIGTERM handlers as described above (idempotent).
void install_interrupt_handlers();
// The signal that arrived (0: none).
int interrupt_signal();
// Throws Error(kInterrupted) when a signal arrived.
void check_interrupt();
// Child processes that get SIGTERM when a signal arrives (at most 16 at a time).
void register_child(pid_t pid);
void unregister_child(pid_t pid);

// ---- The terminal's progress line ----

class ProgressLine {
 public:
  // True when a line should be printed: stderr is a terminal and not quiet.
  static bool wanted(bool quiet);
  // Installs itself as the progress callback when `enabled`; restores the previous one and
  // clears its line when destroyed.
  explicit ProgressLine(bool enabled, double delay_s = 1.5);
  ~ProgressLine();
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  // "12 s", "1 min 10 s", "1 h 02 min".
  static std::string duration_text(double seconds);
  // The line for a stage at `fraction` (< 0: unknown) after `elapsed_s` in it.
  static std::string line_text(std::string_view stage, double fraction, double elapsed_s);

 private:
  using Clock = std::chrono::steady_clock;
  void update(std::string_view stage, double done, double total);
  bool enabled_;
  double delay_s_;
  Clock::time_point start_, stage_start_, last_print_;
  std::string stage_;
  bool shown_ = false;
  std::size_t width_ = 0;
  ProgressCallback previous_;
};

}  // namespace df

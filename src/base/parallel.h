// Work over contiguous ranges on several threads, for the stages whose items are independent
// (the frame analysis, the tempogram's frames): each worker writes only its own range, so the
// result is the same for any number of workers.
//
//   const int w = df::hardware_workers(4);              // the machine's threads, at most 4
//   df::in_parallel(n, w, [&](std::size_t begin, std::size_t end, int worker) { ... });
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <system_error>
#include <thread>
#include <vector>

namespace df {

// The machine's hardware threads, at most `cap`, at least 1.
inline int hardware_workers(int cap) {
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, std::min(hw, cap));
}

// fn(begin, end, worker) over `workers` contiguous ranges of [0, n), worker 0 on this thread; a
// worker whose thread cannot be started runs here after worker 0. The first exception any worker
// throws is rethrown here once all have finished.
template <class Fn>
void in_parallel(std::size_t n, int workers, const Fn& fn) {
  workers = std::max(1, workers);
  std::vector<std::exception_ptr> failed(static_cast<std::size_t>(workers));
  auto run = [&](int w) {
    const std::size_t begin = n * static_cast<std::size_t>(w) / static_cast<std::size_t>(workers);
    const std::size_t end = n * static_cast<std::size_t>(w + 1) / static_cast<std::size_t>(workers);
    try {
      fn(begin, end, w);
    } catch (...) {
      failed[static_cast<std::size_t>(w)] = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  int started = 1;
  try {
    for (; started < workers; ++started) threads.emplace_back(run, started);
  } catch (const std::system_error&) {  // no more threads to be had
  }
  run(0);
  for (int w = started; w < workers; ++w) run(w);
  for (auto& t : threads) t.join();
  for (const auto& e : failed)
    if (e) std::rethrow_exception(e);
}

}  // namespace df

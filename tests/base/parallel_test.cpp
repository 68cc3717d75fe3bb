// in_parallel covers [0, n) once in contiguous ranges, one per worker, and rethrows a worker's
// exception after all have finished.
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <vector>

#include "base/parallel.h"

namespace df {
namespace {

TEST(Parallel, EveryItemOnceInContiguousRangesPerWorker) {
  for (int workers : {1, 2, 3, 7}) {
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{5}, std::size_t{1000}}) {
      std::vector<int> owner(n, -1), hits(n, 0);
      in_parallel(n, workers, [&](std::size_t begin, std::size_t end, int w) {
        for (std::size_t i = begin; i < end; ++i) owner[i] = w, ++hits[i];
      });
      for (std::size_t i = 0; i < n; ++i) {
        EXPECT_EQ(hits[i], 1) << i;
        if (i > 0) {
          EXPECT_LE(owner[i - 1], owner[i]) << "workers " << workers << " item " << i;
        }
      }
      if (n >= static_cast<std::size_t>(workers) && n > 0) {
        EXPECT_EQ(owner.front(), 0);
        EXPECT_EQ(owner.back(), workers - 1);
      }
    }
  }
}

TEST(Parallel, AWorkersExceptionIsRethrownAfterAllFinished) {
  std::atomic<int> finished{0};
  EXPECT_THROW(in_parallel(100, 4,
                           [&](std::size_t, std::size_t, int w) {
                             if (w == 2) throw std::runtime_error("worker 2");
                             ++finished;
                           }),
               std::runtime_error);
  EXPECT_EQ(finished.load(), 3);
}

TEST(Parallel, HardwareWorkersIsWithinOneAndTheCap) {
  EXPECT_EQ(hardware_workers(1), 1);
  EXPECT_EQ(hardware_workers(0), 1);
  EXPECT_GE(hardware_workers(4), 1);
  EXPECT_LE(hardware_workers(4), 4);
}

}  // namespace
}  // namespace df

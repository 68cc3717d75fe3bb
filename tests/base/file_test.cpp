// Atomic writes (base/file.h) into special files: a FIFO (and so /dev/null or /dev/stdout) is
// written into, not replaced by a renamed temporary file.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "base/file.h"
#include "test_util.h"

namespace df {
namespace {

namespace fs = std::filesystem;

TEST(WriteFileAtomic, AFifoIsWrittenIntoAndStaysAFifo) {
  test::TempDir d;
  const fs::path fifo = d / "out.txt";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // A reader first (non-blocking), so that opening the FIFO for writing does not wait.
  const int rfd = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(rfd, 0);
  EXPECT_TRUE(is_special_file(fifo));
  write_file_atomic(fifo, std::string("hello"));
  char buf[16] = {};
  const ssize_t n = ::read(rfd, buf, sizeof buf);
  ::close(rfd);
  EXPECT_EQ(std::string(buf, n > 0 ? static_cast<size_t>(n) : 0), "hello");
  EXPECT_TRUE(fs::is_fifo(fifo)) << "the FIFO was replaced by a file";
  // Nothing else was left in the folder (no temporary file).
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(d.path())) ++entries;
  EXPECT_EQ(entries, 1);
}

TEST(WriteFileAtomic, RegularFilesAndMissingPathsAreNotSpecial) {
  test::TempDir d;
  EXPECT_FALSE(is_special_file(d / "missing.txt"));
  write_file_atomic(d / "a.txt", std::string("x"));
  EXPECT_FALSE(is_special_file(d / "a.txt"));
  EXPECT_FALSE(is_special_file(d.path()));
  EXPECT_EQ(test::read_text(d / "a.txt"), "x");
}

}  // namespace
}  // namespace df

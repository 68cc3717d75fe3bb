#include "base/file.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <fstream>
#include <random>
#include <system_error>

#include <unistd.h>

#include "base/error.h"

namespace df {

namespace fs = std::filesystem;

std::vector<std::uint8_t> read_file_bytes(const fs::path& path, std::uint64_t max_bytes) {
  std::error_code ec;
  auto status = fs::status(path, ec);
  if (ec || !fs::exists(status)) throw input_error(path.string(), ": file not found");
  if (fs::is_directory(status)) throw input_error(path.string(), ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw input_error(path.string(), ": cannot open for reading");
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::uint64_t>(in.tellg());
  if (size > max_bytes) {
    throw input_error(path.string(), ": file too large (", size, " bytes, the limit is ", max_bytes,
                      ")");
  }
  in.seekg(0, std::ios::beg);
  std::vector<std::uint8_t> bytes(size);
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size))) {
    throw input_error(path.string(), ": read error");
  }
  return bytes;
}

std::string read_file_text(const fs::path& path, std::uint64_t max_bytes) {
  auto bytes = read_file_bytes(path, max_bytes);
  return std::string(bytes.begin(), bytes.end());
}

static fs::path temp_sibling(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  std::random_device rd;
  auto name = "." + path.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
              std::to_string(counter++) + "." + std::to_string(rd() % 100000);
  return path.parent_path() / name;
}

void write_file_atomic(const fs::path& path, const std::function<void(std::ostream&)>& write) {
  if (path.empty()) throw output_error("empty output path");
  std::error_code ec;
  const auto parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (!fs::is_directory(parent, ec)) {
    throw output_error(path.string(), ": cannot write: folder ", parent.string(), " does not exist");
  }
  if (fs::is_directory(path, ec)) throw output_error(path.string(), ": cannot write: is a directory");
  if (is_special_file(path)) {
    std::ofstream out(path, std::ios::binary);
    if (!out) throw output_error(path.string(), ": cannot write (permission denied?)");
    write(out);
    out.flush();
    if (!out) throw output_error(path.string(), ": write failed");
    return;
  }
  const auto tmp = temp_sibling(path);
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw output_error(path.string(), ": cannot write (permission denied or read-only)");
      write(out);
      out.flush();
      if (!out) throw output_error(path.string(), ": write failed (disk full?)");
    }
    fs::rename(tmp, path, ec);
    if (ec) throw output_error(path.string(), ": cannot rename temporary file: ", ec.message());
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

void write_file_atomic(const fs::path& path, const std::string& bytes) {
  write_file_atomic(path, [&](std::ostream& os) { os.write(bytes.data(), static_cast<std::streamsize>(bytes.size())); });
}

bool is_special_file(const fs::path& path) {
  std::error_code ec;
  const auto st = fs::status(path, ec);
  return !ec && fs::exists(st) && !fs::is_regular_file(st) && !fs::is_directory(st);
}

std::string lower_extension(const fs::path& path) {
  auto ext = path.extension().string();
  if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace df

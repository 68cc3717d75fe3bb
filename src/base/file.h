// File helpers: whole-file reads with clear errors, and atomic writes (temp file + rename) so
// that a failed run never leaves a partial output behind.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace df {

// Reads the whole file; throws input_error naming the file when it is missing, is a directory,
// cannot be read, or is larger than max_bytes.
std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& path,
                                          std::uint64_t max_bytes = 4ull << 30);
std::string read_file_text(const std::filesystem::path& path,
                           std::uint64_t max_bytes = 4ull << 30);

// Writes `path` atomically: `write` fills a temporary file in the same folder, which is renamed
// over `path` only when `write` returned without throwing. On any failure the temporary file is
// removed, the old `path` (if any) is untouched, and output_error (or the callback's exception)
// propagates. A `path` that is a device or a FIFO (`-o /dev/null`, `/dev/stdout`, a named pipe)
// is written in place: a rename would replace the device itself (is_special_file).
void write_file_atomic(const std::filesystem::path& path,
                       const std::function<void(std::ostream&)>& write);
void write_file_atomic(const std::filesystem::path& path, const std::string& bytes);

// True when `path` exists and is neither a regular file nor a folder (a character or block
// device, a FIFO, a socket): what an output is written into rather than renamed over.
bool is_special_file(const std::filesystem::path& path);

// The lower-case extension of a path without the dot ("glb", "json"); empty when there is none.
std::string lower_extension(const std::filesystem::path& path);

}  // namespace df

// Parsing JSON text and files with errors that name the source (one definition for every reader
// of the project's JSON inputs: motions, curves, splits, metrics, Dance with Melody's files).
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace df {

// Throws input_error("<source>: the file is empty") for blank text and input_error("<source>:
// not valid JSON (truncated or malformed): <the parser's message>") otherwise.
nlohmann::json parse_json(const std::string& text, const std::string& source);

// read_file_text(path, max_bytes) (base/file.h), then parse_json naming the path.
nlohmann::json read_json_file(const std::filesystem::path& path, std::uint64_t max_bytes = 64ull << 20);

}  // namespace df

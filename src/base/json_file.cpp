#include "base/json_file.h"

#include "base/error.h"
#include "base/file.h"

namespace df {

nlohmann::json parse_json(const std::string& text, const std::string& source) {
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw input_error(source, ": the file is empty");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // e.what() is "[json.exception.parse_error.101] parse error at line 1, column 7: ..." or, for
    // a number beyond double (1e999), "[json.exception.out_of_range.406] number overflow ...".
    const std::string what = e.what();
    const auto p = what.find("] ");
    throw input_error(source, ": not valid JSON (truncated or malformed): ",
                      p == std::string::npos ? what : what.substr(p + 2));
  }
}

nlohmann::json read_json_file(const std::filesystem::path& path, std::uint64_t max_bytes) {
  return parse_json(read_file_text(path, max_bytes), path.string());
}

}  // namespace df

#include "pipeline/bundled.h"

#include <cstdlib>
#include <system_error>
#include <vector>

namespace df::pipeline {

namespace fs = std::filesystem;

fs::path exe_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : p.parent_path();
}

fs::path find_bundled(const fs::path& rel) {
  std::vector<fs::path> candidates;
  if (const fs::path dir = exe_dir(); !dir.empty()) {
    candidates.push_back(dir / ".." / ".." / rel);
    candidates.push_back(dir / ".." / "share" / "danceformer" / rel.filename());
  }
  candidates.push_back(rel);
  for (const auto& c : candidates)
    if (fs::exists(c)) return fs::weakly_canonical(c);
  return candidates.front();
}

fs::path default_model_rel() { return fs::path("models") / "danceformer-default.dfm"; }

fs::path resolve_model(const std::string& given) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("DANCEFORMER_MODEL"); env && *env) return env;
  return find_bundled(default_model_rel());
}

}  // namespace df::pipeline

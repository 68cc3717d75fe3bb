// The files that ship with danceformer (the default model, the example song) and where they are
// found: beside a checkout's build (build/bin/..), or in an install (<prefix>/share/danceformer).
#pragma once

#include <filesystem>
#include <string>

namespace df::pipeline {

// The folder of the running executable (empty when /proc/self/exe cannot be read).
std::filesystem::path exe_dir();

// A file that ships with danceformer, by its path in the checkout (e.g. "models/x.dfm"):
// <exe>/../../<rel> (build/bin -> checkout), <exe>/../share/danceformer/<file name> (an
// install), ./<rel>. The first that exists, else the first candidate (so that a "missing"
// error names it).
std::filesystem::path find_bundled(const std::filesystem::path& rel);

// The bundled default model's path in the checkout: models/danceformer-default.dfm.
std::filesystem::path default_model_rel();

// --model, else $DANCEFORMER_MODEL, else the bundled models/danceformer-default.dfm.
std::filesystem::path resolve_model(const std::string& given);

}  // namespace df::pipeline

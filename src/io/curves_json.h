// JSON of motion curves (the RawCurves of src/curves/tcb.h): what `danceformer fit` writes and
// what stage 2 / the key-pose editing round trip read back. Schema: docs/CURVES.md, "JSON".
//
//   df::io::write_curves_json("dance.curves.json", raw);   // atomic; throws output_error
//   df::curves::RawCurves raw = df::io::read_curves_json("dance.curves.json");
#pragma once

#include <filesystem>
#include <string>

#include "curves/tcb.h"

namespace df::io {

inline constexpr const char* kCurvesFormat = "danceformer.curves";
// Version 2 adds the beat pulse ("pulse"); a file without one is written as version 1, so that
// older readers keep reading it and refuse, rather than play unpulsed, one that has it.
inline constexpr int kCurvesVersion = 2;

// Serialises (doubles with round-trip precision). Throws internal_error when `raw` is invalid.
std::string curves_to_json(const curves::RawCurves& raw);
// Parses and validates. Throws input_error("<source>: <problem>") for malformed JSON, a wrong
// "format", an unsupported "version", missing or mistyped fields, wrong array lengths, or
// curves that fail RawCurves::validate.
curves::RawCurves curves_from_json(const std::string& text, const std::string& source);

// Files: write atomically (no partial output), read with clear errors naming the file.
void write_curves_json(const std::filesystem::path& path, const curves::RawCurves& raw);
curves::RawCurves read_curves_json(const std::filesystem::path& path);

}  // namespace df::io

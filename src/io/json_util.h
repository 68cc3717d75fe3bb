// Small helpers shared by the JSON-based readers (internal to src/io).
#pragma once

#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "base/error.h"
#include "base/json_file.h"
#include "motion/math.h"

namespace df::io::detail {

inline const nlohmann::json& member(const nlohmann::json& obj, const char* key,
                                    const std::string& source) {
  if (!obj.is_object()) throw input_error(source, ": the top level is not a JSON object");
  auto it = obj.find(key);
  if (it == obj.end()) throw input_error(source, ": missing field \"", key, "\"");
  return *it;
}

inline double number(const nlohmann::json& v, const std::string& source, const std::string& where) {
  if (!v.is_number()) {
    throw input_error(source, ": ", where, " is not a number (got ", v.type_name(), ")");
  }
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw input_error(source, ": ", where, " is not finite");
  return d;
}

inline void expect_array(const nlohmann::json& v, size_t n, const std::string& source,
                         const std::string& where) {
  if (!v.is_array()) {
    throw input_error(source, ": ", where, " must be an array (got ", v.type_name(), ")");
  }
  if (n != 0 && v.size() != n) {
    throw input_error(source, ": ", where, " must have ", n, " elements (got ", v.size(), ")");
  }
}

inline motion::Vec3 vec3(const nlohmann::json& v, const std::string& source, const std::string& where) {
  expect_array(v, 3, source, where);
  return {number(v[0], source, where), number(v[1], source, where), number(v[2], source, where)};
}

// A quaternion (x, y, z, w) whose norm must be within 1 % of 1; returned normalised.
inline motion::Quat quat(const nlohmann::json& v, const std::string& source, const std::string& where) {
  expect_array(v, 4, source, where);
  motion::Quat q{number(v[0], source, where), number(v[1], source, where),
                 number(v[2], source, where), number(v[3], source, where)};
  const double n = motion::norm(q);
  if (std::abs(n - 1.0) > 1e-2) {
    throw input_error(source, ": ", where, " is not a unit quaternion (norm ", n, ")");
  }
  return motion::normalized(q);
}

// Appends a double with 9 significant digits (1e-9 relative), the JSON writers' precision.
inline void append_number(std::string& out, double v) {
  char buf[32];
  if (v == 0) v = 0;  // no "-0"
  auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9);
  out.append(buf, r.ptr);
}

}  // namespace df::io::detail

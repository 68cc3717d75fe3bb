// The metrics table as JSON (written and read back) and as text (eval/motion_metrics.h).
#include "eval/motion_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "base/error.h"
#include "base/json_file.h"
#include "base/file.h"

namespace df::eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace


namespace {

struct Field {
  const char* key;
  double MetricsRow::*member;
  const char* header;
};
constexpr Field kFields[] = {
    {"npss", &MetricsRow::npss, "NPSS-"},     {"pfd", &MetricsRow::pfd, "PFD-"},
    {"vfd", &MetricsRow::vfd, "VFD-"},        {"pvar", &MetricsRow::pvar, "PVar+"},
    {"bc", &MetricsRow::bc, "BC+"},           {"fid_k", &MetricsRow::fid_k, "FID_k-"},
    {"fid_g", &MetricsRow::fid_g, "FID_g-"},  {"div_k", &MetricsRow::div_k, "Div_k"},
    {"div_g", &MetricsRow::div_g, "Div_g"},   {"bas", &MetricsRow::bas, "BAS+"},
    {"foot_skating", &MetricsRow::foot_skating, "FootSk-"},
    {"jerk", &MetricsRow::jerk, "Jerk-"},
};

nlohmann::ordered_json settings_json(const MetricsOptions& o) {
  nlohmann::ordered_json s;
  s["bc_sigma_s"] = o.bc_sigma_s;
  s["bc_speed_smoothing_s"] = o.bc_speed_smoothing_s;
  s["npss_complex_power"] = o.npss_complex_power;
  s["kinetic_corrected"] = o.kinetic_corrected;
  s["geometric_corrected"] = o.geometric_corrected;
  s["bas_kernels_in_seconds"] = o.bas_kernels_in_seconds;
  s["foot_skating_corrected"] = o.foot_skating_corrected;
  s["foot_skating_speed_m_per_s"] = o.foot_skating_speed_m_per_s;
  s["fd_eps"] = o.fd_eps;
  return s;
}

std::string format_value(double v) {
  if (std::isnan(v)) return "-";
  char buf[32];
  const double a = std::abs(v);
  if (a != 0 && (a >= 1e6 || a < 1e-3)) {
    std::snprintf(buf, sizeof buf, "%.3e", v);
  } else if (a >= 1000) {
    std::snprintf(buf, sizeof buf, "%.1f", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.4f", v);
  }
  return buf;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> metric_units(const MetricsOptions& o) {
  char bc[160], bas[200], fs[200];
  std::snprintf(bc, sizeof bc,
                "ratio in [0,1]; sigma %.4g s; kinematic beats = local minima of the mean joint "
                "speed%s",
                o.bc_sigma_s, o.bc_speed_smoothing_s > 0 ? " (smoothed)" : "");
  if (o.bas_kernels_in_seconds) {
    std::snprintf(bas, sizeof bas, "ratio in [0,1]; Bailando; smoothing 0.0833 s, sigma 0.05 s");
  } else {
    std::snprintf(bas, sizeof bas,
                  "ratio in [0,1]; Bailando; smoothing 5 frames, sigma 3 frames at %g fps "
                  "(= %.4g s)",
                  o.fps, 3.0 / o.fps);
  }
  std::snprintf(fs, sizeof fs, "ratio of sliding to contact frames; LODGE; threshold %.4g m/s%s",
                o.foot_skating_speed_m_per_s,
                o.foot_skating_corrected ? " on the horizontal speed" : " on |mean(v_x, v_z)|");
  std::vector<std::pair<std::string, std::string>> units = {
      {"npss", std::string("dimensionless; power-weighted EMD over frequency bins; T x 24 x 7 "
                           "(quaternion + position m)") +
                   (o.npss_complex_power ? "; |FFT|^2" : "; Re(FFT)^2 as the official code")},
      {"pfd", "m^2; per-frame root-relative joint positions, 72-d"},
      {"vfd", "(m/s)^2; per-frame world joint velocities, 72-d"},
      {"pvar", "m^2; variance across clips at the same time index, summed over xyz"},
      {"bc", bc},
      {"fid_k", std::string("dimensionless; 72-d kinetic features standardised by the reference") +
                    (o.kinetic_corrected ? "; corrected EE" : "; reference EE bug")},
      {"fid_g", std::string("dimensionless; 32-d geometric features standardised by the "
                            "reference") +
                    (o.geometric_corrected ? "; corrected" : "; reference quirks")},
      {"div_k", "dimensionless; mean pairwise distance of standardised kinetic features"},
      {"div_g", "dimensionless; mean pairwise distance of standardised geometric features"},
      {"bas", bas},
      {"foot_skating", fs},
      {"jerk", "m/s^3; mean third-difference joint jerk"},
  };
  for (const auto& f : dance_measure_fields()) {
    units.emplace_back(f.key, std::string(f.unit) + (f.member == &DanceMeasures::jerk25_m_per_s3
                                                           ? ""
                                                           : "; at 60 fps"));
  }
  return units;
}

std::string metrics_json(const MetricsReport& report) {
  nlohmann::ordered_json j;
  j["fps"] = report.options.fps;
  nlohmann::ordered_json units;
  for (const auto& [k, v] : metric_units(report.options)) units[k] = v;
  j["units"] = units;
  j["settings"] = settings_json(report.options);
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (const auto& r : report.rows) {
    nlohmann::ordered_json o;
    o["name"] = r.name;
    for (const auto& f : kFields) {
      const double v = r.*(f.member);
      if (std::isfinite(v)) {
        o[f.key] = v;
      } else {
        o[f.key] = nullptr;
      }
    }
    for (const auto& f : dance_measure_fields()) {
      const double v = r.dance.*(f.member);
      if (std::isfinite(v)) {
        o[f.key] = v;
      } else {
        o[f.key] = nullptr;
      }
    }
    rows.push_back(o);
  }
  j["rows"] = rows;
  return j.dump(2) + "\n";
}

void write_metrics_json(const std::filesystem::path& path, const MetricsReport& report) {
  write_file_atomic(path, metrics_json(report));
}

MetricsReport read_metrics_json(const std::filesystem::path& path) {
  const nlohmann::json j = read_json_file(path);
  auto number = [&](const nlohmann::json& o, const char* key, const std::string& where) {
    if (!o.contains(key)) throw input_error(path.string(), ": ", where, " has no \"", key, "\"");
    const auto& v = o.at(key);
    if (v.is_null()) return kNaN;
    if (!v.is_number()) {
      throw input_error(path.string(), ": ", where, " \"", key, "\" is not a number or null");
    }
    return v.get<double>();
  };
  if (!j.is_object()) throw input_error(path.string(), ": the top level is not an object");
  MetricsReport r;
  r.options.fps = number(j, "fps", "the top level");
  if (!std::isfinite(r.options.fps) || r.options.fps <= 0)
    throw input_error(path.string(), ": \"fps\" must be > 0");
  if (j.contains("settings") && j["settings"].is_object()) {
    const auto& s = j["settings"];
    auto get_d = [&](const char* k, double& dst) {
      if (s.contains(k) && s[k].is_number()) dst = s[k].get<double>();
    };
    auto get_b = [&](const char* k, bool& dst) {
      if (s.contains(k) && s[k].is_boolean()) dst = s[k].get<bool>();
    };
    get_d("bc_sigma_s", r.options.bc_sigma_s);
    get_d("bc_speed_smoothing_s", r.options.bc_speed_smoothing_s);
    get_b("npss_complex_power", r.options.npss_complex_power);
    get_b("kinetic_corrected", r.options.kinetic_corrected);
    get_b("geometric_corrected", r.options.geometric_corrected);
    get_b("bas_kernels_in_seconds", r.options.bas_kernels_in_seconds);
    get_b("foot_skating_corrected", r.options.foot_skating_corrected);
    get_d("foot_skating_speed_m_per_s", r.options.foot_skating_speed_m_per_s);
    get_d("fd_eps", r.options.fd_eps);
  }
  if (!j.contains("rows") || !j["rows"].is_array())
    throw input_error(path.string(), ": \"rows\" is missing or not an array");
  int i = 0;
  for (const auto& o : j["rows"]) {
    const std::string where = "row " + std::to_string(i++);
    if (!o.is_object()) throw input_error(path.string(), ": ", where, " is not an object");
    if (!o.contains("name") || !o["name"].is_string())
      throw input_error(path.string(), ": ", where, " has no string \"name\"");
    MetricsRow row;
    row.name = o["name"].get<std::string>();
    for (const auto& f : kFields) row.*(f.member) = number(o, f.key, where);
    // The dance measures came later: a file without them reads them as NaN.
    for (const auto& f : dance_measure_fields())
      row.dance.*(f.member) = o.contains(f.key) ? number(o, f.key, where) : kNaN;
    r.rows.push_back(row);
  }
  return r;
}

std::string format_metrics_table(const MetricsReport& report) {
  size_t name_w = 12;
  for (const auto& r : report.rows) name_w = std::max(name_w, r.name.size());
  constexpr int kColW = 11;
  std::ostringstream os;
  char buf[64];
  // One table: the header, then a row per report row, `cell(row, c)` for column c.
  auto table = [&](const std::vector<const char*>& headers, auto cell) {
    os << std::string(name_w, ' ');
    for (const char* h : headers) {
      std::snprintf(buf, sizeof buf, " %*s", kColW, h);
      os << buf;
    }
    os << "\n";
    for (const auto& r : report.rows) {
      os << r.name << std::string(name_w - r.name.size(), ' ');
      for (size_t c = 0; c < headers.size(); ++c) {
        std::snprintf(buf, sizeof buf, " %*s", kColW, format_value(cell(r, c)).c_str());
        os << buf;
      }
      os << "\n";
    }
  };
  std::vector<const char*> headers;
  for (const auto& f : kFields) headers.push_back(f.header);
  table(headers, [](const MetricsRow& r, size_t c) { return r.*(kFields[c].member); });
  os << "\ndance quality and physical measures (at " << kDanceMeasuresFps
     << " fps; real dancers: ../shared/tools/dance_check.py --help)\n";
  const auto& dance = dance_measure_fields();
  headers.clear();
  for (const auto& f : dance) headers.push_back(f.header);
  table(headers, [&](const MetricsRow& r, size_t c) { return r.dance.*(dance[c].member); });
  os << "(- lower is better, + higher is better; '-' in a cell: undefined for that row)\n";
  os << "fps: " << report.options.fps << " (every clip resampled to it)\n";
  for (const auto& [k, v] : metric_units(report.options)) os << "  " << k << ": " << v << "\n";
  return os.str();
}

}  // namespace df::eval

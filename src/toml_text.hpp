// TOML text forms of values for the files sphshear writes (resolved inputs, laws, calibration results):
// doubles that read back to the same bits, quoted strings.
#pragma once

#include <cmath>
#include <string>

#include <fmt/format.h>

namespace sph::toml_text {

// A double as a TOML float that reads back to the same bits: fmt's "{}" is the shortest round-trip form; ".0"
// is appended when it looks like an integer, so the key stays a float. NaN and infinities are spelled the TOML
// way (nan, inf, -inf).
inline std::string number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

// A string as a TOML basic string (quoted, with escapes for '"', '\' and control characters).
inline std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (u < 0x20 || u == 0x7f)
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(u));
        else
          out += ch;
    }
  }
  return out + "\"";
}

}  // namespace sph::toml_text

// TOML text forms of values for the files sphshear writes (resolved inputs, laws, calibration results):
// doubles that read back to the same bits, quoted strings.
#pragma once

#include <cmath>
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace sph::toml_text {

// Where `text` has a byte that the TOML parser must not see, as "line L, column C: what", or "" if none:
// - a control character other than tab, newline and carriage return (TOML allows none, in strings neither);
// - one of U+00A1..U+0499 (Latin-1 letters, Greek, most of Cyrillic) anywhere but in a comment: the parser of
//   toml++ 3.3 (Debian 12) reaches __builtin_unreachable, undefined behaviour, when it asks whether such a
//   character is whitespace, and it asks that while it scans a bare value up to its end, strings included
//   (found by fuzzing: fuzz/fuzz_config.cpp). In a basic string the escape \uXXXX gives the same character;
// - any other non-ASCII byte outside a string or a comment (TOML allows none there).
// The loaders refuse such text before they parse it.
inline std::string unparseable_byte(std::string_view text) {
  enum class State { Normal, Comment, Basic, Literal, MultiBasic, MultiLiteral };
  State state = State::Normal;
  int line = 1, column = 0;
  auto starts = [&](std::size_t i, const char* t) { return text.substr(i, 3) == t; };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    ++column;
    if ((c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7F)
      return fmt::format("line {}, column {}: the control character U+{:04X}", line, column, static_cast<unsigned>(c));
    if (c == '\n') {
      ++line;
      column = 0;
      if (state == State::Comment || state == State::Basic || state == State::Literal) state = State::Normal;
      continue;
    }
    if (state != State::Comment && c >= 0xC2 && c <= 0xD2 && i + 1 < text.size()) {
      const unsigned next = static_cast<unsigned char>(text[i + 1]);
      const unsigned code = ((c & 0x1Fu) << 6) | (next & 0x3Fu);
      if ((next & 0xC0u) == 0x80u && code >= 0xA1 && code <= 0x499)
        return fmt::format("line {}, column {}: the character U+{:04X}, which the TOML parser of this build (toml++ "
                           "3.3) cannot read safely outside a comment; in a basic string write it as \\u{:04X}",
                           line, column, code, code);
    }
    switch (state) {
      case State::Normal:
        if (c == '#') state = State::Comment;
        else if (starts(i, "\"\"\"")) { state = State::MultiBasic; i += 2; column += 2; }
        else if (starts(i, "'''")) { state = State::MultiLiteral; i += 2; column += 2; }
        else if (c == '"') state = State::Basic;
        else if (c == '\'') state = State::Literal;
        else if (c >= 0x80)
          return fmt::format("line {}, column {}: a non-ASCII character outside a string or a comment", line, column);
        break;
      case State::Comment: break;
      case State::Basic:
        if (c == '\\' && i + 1 < text.size() && text[i + 1] != '\n') { ++i; ++column; }
        else if (c == '"') state = State::Normal;
        break;
      case State::Literal:
        if (c == '\'') state = State::Normal;
        break;
      case State::MultiBasic:
        if (c == '\\' && i + 1 < text.size() && text[i + 1] != '\n') { ++i; ++column; }
        else if (starts(i, "\"\"\"")) { state = State::Normal; i += 2; column += 2; }
        break;
      case State::MultiLiteral:
        if (starts(i, "'''")) { state = State::Normal; i += 2; column += 2; }
        break;
    }
  }
  return std::string();
}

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

// A string as a TOML basic string: quoted, with escapes for '"', '\', control characters and every non-ASCII
// character.
inline std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char ch = s[i];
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
        if (u < 0x20 || u == 0x7f) {
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(u));
        } else if (u >= 0x80) {
          // A UTF-8 sequence as its \u or \U escape, so that what sphshear writes it can read back
          // (unparseable_byte refuses some characters unescaped); an invalid sequence is kept as it is.
          const int len = u >= 0xF0 && u <= 0xF4 ? 4 : u >= 0xE0 ? 3 : u >= 0xC2 && u <= 0xDF ? 2 : 0;
          unsigned code = len == 4 ? (u & 0x07u) : len == 3 ? (u & 0x0Fu) : (u & 0x1Fu);
          bool valid = len > 0 && i + len <= s.size();
          for (int k = 1; valid && k < len; ++k) {
            const auto c = static_cast<unsigned char>(s[i + k]);
            valid = (c & 0xC0u) == 0x80u;
            code = (code << 6) | (c & 0x3Fu);
          }
          valid = valid && !(len == 3 && (code < 0x800 || (code >= 0xD800 && code <= 0xDFFF))) &&
                  !(len == 4 && (code < 0x10000 || code > 0x10FFFF));
          if (valid) {
            out += code <= 0xFFFF ? fmt::format("\\u{:04X}", code) : fmt::format("\\U{:08X}", code);
            i += static_cast<std::size_t>(len - 1);
          } else {
            out += ch;
          }
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

}  // namespace sph::toml_text

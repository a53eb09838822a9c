// The machine-readable output of `--json` (docs/output.md): a small JSON value (null, booleans, numbers,
// strings, arrays, objects in insertion order) and its text. Numbers are written as the shortest text that
// reads back as the same double; NaN and infinities, which JSON lacks, as null. No Kokkos header.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

namespace sph {

class Json {
 public:
  enum class Kind { Null, Bool, Number, Integer, String, Array, Object };

  Json() = default;  // null
  Json(std::nullptr_t) {}
  Json(bool b) : kind_(Kind::Bool), bool_(b) {}
  Json(double x) : kind_(Kind::Number), number_(x) {}
  Json(int i) : kind_(Kind::Integer), integer_(i) {}
  Json(long i) : kind_(Kind::Integer), integer_(i) {}
  Json(long long i) : kind_(Kind::Integer), integer_(i) {}
  Json(const char* s) : kind_(Kind::String), string_(s) {}
  Json(std::string s) : kind_(Kind::String), string_(std::move(s)) {}

  static Json array() {
    Json j;
    j.kind_ = Kind::Array;
    return j;
  }
  static Json object() {
    Json j;
    j.kind_ = Kind::Object;
    return j;
  }
  template <class T>
  static Json array_of(const std::vector<T>& values) {
    Json j = array();
    for (const T& v : values) j.push(Json(v));
    return j;
  }

  Kind kind() const { return kind_; }
  // Appends to an array.
  Json& push(Json value) {
    items_.emplace_back(std::string(), std::move(value));
    return *this;
  }
  // Adds a member to an object (names are not checked for duplicates: each caller writes each name once).
  Json& set(const std::string& name, Json value) {
    items_.emplace_back(name, std::move(value));
    return *this;
  }
  // The member `name` of an object (nullptr when absent).
  const Json* find(const std::string& name) const {
    for (const auto& [n, v] : items_)
      if (n == name) return &v;
    return nullptr;
  }

  // The text, indented by `indent` spaces per level, with a final newline at the top level.
  std::string dump(int indent = 2) const {
    std::string out;
    write(out, indent, 0);
    out += '\n';
    return out;
  }

 private:
  static void quote(std::string& out, const std::string& s) {
    out += '"';
    for (const unsigned char c : s) {
      switch (c) {
        case '"': out += "\\\""; break;
        case '\\': out += "\\\\"; break;
        case '\n': out += "\\n"; break;
        case '\r': out += "\\r"; break;
        case '\t': out += "\\t"; break;
        default:
          if (c < 0x20)
            out += fmt::format("\\u{:04x}", static_cast<unsigned>(c));
          else
            out += static_cast<char>(c);  // UTF-8 passes through
      }
    }
    out += '"';
  }
  void write(std::string& out, int indent, int level) const {
    const std::string pad(static_cast<std::size_t>(indent * (level + 1)), ' ');
    const std::string end_pad(static_cast<std::size_t>(indent * level), ' ');
    switch (kind_) {
      case Kind::Null: out += "null"; return;
      case Kind::Bool: out += bool_ ? "true" : "false"; return;
      case Kind::Integer: out += std::to_string(integer_); return;
      case Kind::Number: out += std::isfinite(number_) ? fmt::format("{}", number_) : std::string("null"); return;
      case Kind::String: quote(out, string_); return;
      case Kind::Array:
      case Kind::Object: {
        const bool obj = kind_ == Kind::Object;
        if (items_.empty()) {
          out += obj ? "{}" : "[]";
          return;
        }
        out += obj ? "{\n" : "[\n";
        for (std::size_t k = 0; k < items_.size(); ++k) {
          out += pad;
          if (obj) {
            quote(out, items_[k].first);
            out += ": ";
          }
          items_[k].second.write(out, indent, level + 1);
          out += k + 1 < items_.size() ? ",\n" : "\n";
        }
        out += end_pad + (obj ? "}" : "]");
        return;
      }
    }
  }

  Kind kind_ = Kind::Null;
  bool bool_ = false;
  double number_ = 0.0;
  long long integer_ = 0;
  std::string string_;
  std::vector<std::pair<std::string, Json>> items_;
};

// {"value": v, "unit": u}: an input or a derived number without an error.
inline Json with_unit(double value, const std::string& unit) {
  return Json::object().set("value", value).set("unit", unit);
}

// {"value": v, "stderr": e, "unit": u}: a measured or predicted quantity.
inline Json quantity(double value, double stderr_, const std::string& unit) {
  return Json::object().set("value", value).set("stderr", stderr_).set("unit", unit);
}

}  // namespace sph

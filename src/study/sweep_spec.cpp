// The sweep file (`sphshear sweep FILE.toml`, docs/sweep.md): its TOML read into a SweepSpec
// (study/sweep_plan.hpp). Kept apart from the code that plans and runs the sweep because it holds no Kokkos
// code: a GPU build compiles it with the host compiler alone (CMakeLists.txt).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "study/sweep_plan.hpp"
#include "io/toml_text.hpp"

namespace fs = std::filesystem;

namespace sph {

// ---------------------------------------------------------------------------------------------------
// Sweep input

namespace {

std::vector<double> number_list(const toml::table& t, const char* key, const std::string& where) {
  const toml::node* node = t.get(key);
  if (!node) throw ConfigError(fmt::format("{}: missing key 'grid.{}' (a list of numbers)", where, key));
  const toml::array* arr = node->as_array();
  if (!arr || arr->empty())
    throw ConfigError(fmt::format("{}: 'grid.{}' must be a non-empty list of numbers", where, key));
  std::vector<double> out;
  for (const toml::node& v : *arr) {
    if (auto d = v.value<double>()) {
      if (!std::isfinite(*d) || *d <= 0.0)
        throw ConfigError(fmt::format("{}: grid.{} holds {}, allowed: finite values > 0", where, key, *d));
      out.push_back(*d);
    } else {
      throw ConfigError(fmt::format("{}: grid.{} must hold numbers only", where, key));
    }
  }
  return out;
}

void reject_unknown(const toml::table& t, const std::vector<std::string>& allowed, const std::string& section,
                    const std::string& where) {
  for (auto&& [k, v] : t) {
    (void)v;
    if (std::find(allowed.begin(), allowed.end(), std::string(k.str())) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ConfigError(fmt::format("{}: unknown key '{}{}' (allowed: {})", where,
                                    section.empty() ? "" : section + ".", k.str(), list));
    }
  }
}

}  // namespace

SweepSpec parse_sweep_spec(const std::string& text, const std::string& origin, const std::string& base_dir) {
  if (const std::string at = toml_text::unparseable_byte(text); !at.empty())
    throw ConfigError(fmt::format("{}: TOML syntax error at {}",
                                  origin, at));
  toml::table root;
  try {
    root = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    throw ConfigError(fmt::format("{}:{}: TOML syntax error: {}", origin, e.source().begin.line, e.description()));
  }
  reject_unknown(root, {"sweep", "grid", "tiers", "base"}, "", origin);
  SweepSpec spec;
  bool explicit_default_tier = false;
  if (const toml::table* s = root["sweep"].as_table()) {
    reject_unknown(*s, {"name", "output_dir", "max_re_system", "default_tier", "similarity_checks", "seeds"}, "sweep",
                   origin);
    auto text = [&](const char* key, std::string& out) {
      if (const toml::node* n = s->get(key)) {
        if (!n->is_string()) throw ConfigError(fmt::format("{}: sweep.{} must be a string", origin, key));
        out = n->value<std::string>().value_or(out);
      }
    };
    text("name", spec.name);
    text("output_dir", spec.output_dir);
    if (s->get("default_tier")) explicit_default_tier = true;
    text("default_tier", spec.default_tier);
    if (const toml::node* n = s->get("max_re_system")) {
      if (!n->is_number()) throw ConfigError(fmt::format("{}: sweep.max_re_system must be a number", origin));
      spec.max_re_system = n->value<double>().value_or(spec.max_re_system);
    }
    if (const toml::node* n = s->get("similarity_checks")) {
      if (!n->is_integer()) throw ConfigError(fmt::format("{}: sweep.similarity_checks must be an integer", origin));
      spec.similarity_checks = n->value<std::int64_t>().value_or(0);
    }
    if (const toml::node* n = s->get("seeds")) {
      if (!n->is_integer()) throw ConfigError(fmt::format("{}: sweep.seeds must be an integer", origin));
      spec.seeds = n->value<std::int64_t>().value_or(spec.seeds);
    }
  }
  if (spec.seeds < 1 || spec.seeds > 100)
    throw ConfigError(fmt::format("{}: sweep.seeds = {} is out of range (allowed: 1..100)", origin, spec.seeds));
  if (!(spec.max_re_system > 0.0))
    throw ConfigError(fmt::format("{}: sweep.max_re_system = {} is out of range (allowed: > 0)", origin, spec.max_re_system));
  if (spec.similarity_checks < 0 || spec.similarity_checks > 100)
    throw ConfigError(fmt::format("{}: sweep.similarity_checks = {} is out of range (allowed: 0..100)", origin,
                                  spec.similarity_checks));
  if (spec.output_dir.empty()) spec.output_dir = spec.name;
  if (fs::path(spec.output_dir).is_relative()) spec.output_dir = (fs::path(base_dir) / spec.output_dir).string();

  const toml::table* grid = root["grid"].as_table();
  if (!grid) throw ConfigError(fmt::format("{}: missing table [grid] (spacing, shear_rate, eta0, B)", origin));
  reject_unknown(*grid, {"spacing", "shear_rate", "eta0", "B"}, "grid", origin);
  spec.spacing = number_list(*grid, "spacing", origin);
  spec.shear_rate = number_list(*grid, "shear_rate", origin);
  spec.eta0 = number_list(*grid, "eta0", origin);
  spec.B = number_list(*grid, "B", origin);

  if (const toml::table* base = root["base"].as_table()) {
    std::ostringstream os;
    os << *base;
    spec.base = parse_config(os.str(), origin + " [base]");
  } else {
    spec.base = default_config();
  }
  if (const toml::table* tiers = root["tiers"].as_table()) {
    for (auto&& [k, v] : *tiers) {
      const auto cap = v.value<double>();
      if (!cap || std::isnan(*cap) || *cap < 0 || *cap > 9.2e18)
        throw ConfigError(fmt::format("{}: tiers.{} must be a step cap >= 0 (0: no cap)", origin, k.str()));
      spec.tiers[std::string(k.str())] = static_cast<std::int64_t>(*cap);
    }
  }
  if (spec.tiers.empty()) {
    spec.tiers["complete"] = 0;
    if (!explicit_default_tier) spec.default_tier = "complete";
  }
  if (!spec.tiers.count(spec.default_tier))
    throw ConfigError(fmt::format("{}: sweep.default_tier = '{}' is not one of the [tiers]", origin, spec.default_tier));

  return spec;
}

SweepSpec load_sweep_spec(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(fmt::format("cannot read the sweep file '{}'", path));
  std::ostringstream text;
  text << in.rdbuf();
  const std::string dir = fs::path(path).has_parent_path() ? fs::path(path).parent_path().string() : ".";
  return parse_sweep_spec(text.str(), path, dir);
}

}  // namespace sph

// Input of one run: TOML parsing, overrides, validation, serialisation and derived quantities (config.hpp).
//
// Every key is listed once in kKeys below, with a pointer to its field. Parsing, overrides, to_toml and the
// "allowed keys" lists of error messages all walk that one table, so a new key needs one line there (plus its
// range check in validate(), its default in config.hpp and its row in docs/input.md).
#include "io/config.hpp"
#include "io/toml_text.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>
#include <variant>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "sphshear_config.hpp"

namespace sph {
namespace {

// Points at the field of one key inside a Config; the alternative held gives the key's type.
using FieldRef = std::variant<std::int64_t*, double*, bool*, std::string*>;

struct KeySpec {
  const char* section;
  const char* name;
  FieldRef (*field)(Config&);  // the field of this key in a given Config
};

#define SPH_CONFIG_KEY(sec, key) \
  KeySpec { #sec, #key, [](Config& c) -> FieldRef { return &c.sec.key; } }

// All keys, grouped by section, in the order of docs/input.md and of to_toml().
const KeySpec kKeys[] = {
    SPH_CONFIG_KEY(particles, n_per_side),
    SPH_CONFIG_KEY(particles, spacing),
    SPH_CONFIG_KEY(particles, h_over_s),
    SPH_CONFIG_KEY(fluid, rho0),
    SPH_CONFIG_KEY(fluid, eos_exponent),
    SPH_CONFIG_KEY(fluid, B),
    SPH_CONFIG_KEY(fluid, eta0),
    SPH_CONFIG_KEY(fluid, xi),
    SPH_CONFIG_KEY(fluid, epsilon),
    SPH_CONFIG_KEY(fluid, kernel),
    SPH_CONFIG_KEY(fluid, viscosity),
    SPH_CONFIG_KEY(shear, shear_rate),
    SPH_CONFIG_KEY(shear, total_strain),
    SPH_CONFIG_KEY(shear, pre_strain),
    SPH_CONFIG_KEY(packing, start),
    SPH_CONFIG_KEY(packing, perturbation),
    SPH_CONFIG_KEY(packing, seed),
    SPH_CONFIG_KEY(packing, tolerance),
    SPH_CONFIG_KEY(packing, max_steps),
    SPH_CONFIG_KEY(output, file),
    SPH_CONFIG_KEY(output, sample_every),
    SPH_CONFIG_KEY(output, snapshot_every),
    SPH_CONFIG_KEY(output, structure_every),
    SPH_CONFIG_KEY(output, checkpoint_every),
    SPH_CONFIG_KEY(output, checkpoint_seconds),
    SPH_CONFIG_KEY(run, step_limit),
    SPH_CONFIG_KEY(run, allow_long),
    SPH_CONFIG_KEY(run, neighbor_skin),
    SPH_CONFIG_KEY(run, pair_list),
    SPH_CONFIG_KEY(run, reorder),
    SPH_CONFIG_KEY(run, min_window_samples),
};
#undef SPH_CONFIG_KEY

const char* const kSections[] = {"particles", "fluid", "shear", "packing", "output", "run"};

bool is_section(std::string_view name) {
  for (const char* s : kSections)
    if (name == s) return true;
  return false;
}

const KeySpec* find_key(std::string_view section, std::string_view name) {
  for (const KeySpec& k : kKeys)
    if (section == k.section && name == k.name) return &k;
  return nullptr;
}

std::string full_name(const KeySpec& k) { return std::string(k.section) + "." + k.name; }

std::string allowed_sections() {
  std::string out;
  for (const char* s : kSections) out += (out.empty() ? "" : ", ") + std::string(s);
  return out;
}

std::string allowed_keys_of(std::string_view section) {
  std::string out;
  for (const KeySpec& k : kKeys)
    if (section == k.section) out += (out.empty() ? "" : ", ") + std::string(k.name);
  return out;
}

std::string unknown_key_message(std::string_view section, std::string_view name) {
  return fmt::format("unknown key '{}.{}' (allowed keys of [{}]: {})", section, name, section,
                     allowed_keys_of(section));
}

std::string unknown_section_message(std::string_view section) {
  return fmt::format("unknown section [{}] (allowed sections: {})", section, allowed_sections());
}

// ---- Text forms of values -------------------------------------------------------------------------

// Text forms of values (src/toml_text.hpp).
std::string toml_float(double v) { return toml_text::number(v); }
std::string toml_string(const std::string& s) { return toml_text::quoted(s); }

// A TOML node in words, for type errors: "string \"abc\"", "float 1.5", "array", ...
std::string describe(const toml::node& node) {
  if (auto v = node.as_string()) return "string " + toml_string(v->get());
  if (auto v = node.as_integer()) return fmt::format("integer {}", v->get());
  if (auto v = node.as_floating_point()) return "float " + toml_float(v->get());
  if (auto v = node.as_boolean()) return v->get() ? "boolean true" : "boolean false";
  if (node.is_table()) return "a table";
  if (node.is_array()) return "an array";
  return "a date/time";
}

// "origin:line:column" of a source position, or just "origin" when the position is unknown.
std::string location(const std::string& origin, const toml::source_position& pos) {
  if (pos.line == 0) return origin;
  return fmt::format("{}:{}:{}", origin, pos.line, pos.column);
}

// True if `s` is well-formed UTF-8 (TOML text must be; a bare --set value might not be).
bool is_valid_utf8(const std::string& s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t len = 0;
    std::uint32_t cp = 0;
    if (c < 0x80) { ++i; continue; }
    if ((c & 0xE0) == 0xC0) { len = 2; cp = c & 0x1F; }
    else if ((c & 0xF0) == 0xE0) { len = 3; cp = c & 0x0F; }
    else if ((c & 0xF8) == 0xF0) { len = 4; cp = c & 0x07; }
    else return false;
    if (i + len > s.size()) return false;
    for (std::size_t k = 1; k < len; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    // Reject overlong forms, UTF-16 surrogates and code points beyond U+10FFFF.
    static const std::uint32_t min_for_len[] = {0, 0, 0x80, 0x800, 0x10000};
    if (cp < min_for_len[len] || (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF) return false;
    i += len;
  }
  return true;
}

// ---- Storing a TOML value into a field --------------------------------------------------------------

// The type a field expects, in words, for error messages.
const char* expected_type(const FieldRef& field) {
  if (std::holds_alternative<double*>(field)) return "a float (integers are accepted)";
  if (std::holds_alternative<std::int64_t*>(field))
    return "an integer (an integral-valued float such as 1e4 is accepted)";
  if (std::holds_alternative<bool*>(field)) return "a boolean (true or false)";
  return "a string";
}

// Stores `node` into `field` if its type fits the key, else throws ConfigError prefixed with `where`.
// Floats accept integers; integers accept floats only when finite and integral-valued (1e4, not 1.5).
void assign(const FieldRef& field, const toml::node& node, const std::string& key, const std::string& where) {
  const auto type_error = [&] {
    return ConfigError(
        fmt::format("{}key '{}' must be {}, got {}", where, key, expected_type(field), describe(node)));
  };
  if (auto p = std::get_if<double*>(&field)) {
    if (auto v = node.as_floating_point()) **p = v->get();
    else if (auto i = node.as_integer()) **p = static_cast<double>(i->get());
    else throw type_error();
  } else if (auto p = std::get_if<std::int64_t*>(&field)) {
    if (auto i = node.as_integer()) {
      **p = i->get();
    } else if (auto v = node.as_floating_point()) {
      const double d = v->get();
      // int64 holds exactly the doubles in [-2^63, 2^63).
      const bool integral = std::isfinite(d) && std::trunc(d) == d && d >= -9223372036854775808.0 &&
                            d < 9223372036854775808.0;
      if (!integral) throw type_error();
      **p = static_cast<std::int64_t>(d);
    } else {
      throw type_error();
    }
  } else if (auto p = std::get_if<bool*>(&field)) {
    if (auto b = node.as_boolean()) **p = b->get();
    else throw type_error();
  } else if (auto p = std::get_if<std::string*>(&field)) {
    if (auto s = node.as_string()) **p = s->get();
    else throw type_error();
  }
}

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(first, last - first + 1));
}

// ---- Range checks -------------------------------------------------------------------------------------

std::string value_text(double v) { return toml_float(v); }
std::string value_text(std::int64_t v) { return fmt::format("{}", v); }

// Throws "key = value is out of range (allowed: range)" unless `ok`.
template <class T>
void require(bool ok, const char* key, T value, const char* range) {
  if (!ok) throw ConfigError(fmt::format("{} = {} is out of range (allowed: {})", key, value_text(value), range));
}

// ---- Derived quantities -----------------------------------------------------------------------------

// ceil(total_strain / (shear_rate dt)), robust against round-off: a quotient within 1e-9 (relative) of an
// integer counts as that integer, so 50 / (1000 * 5e-6) gives 10000 even if the floating-point quotient is
// 10000.000000000002. Saturates at the largest int64 (far beyond any step limit) instead of overflowing.
std::int64_t steps_for_strain(double total_strain, double shear_rate, double dt) {
  if (shear_rate == 0.0) return 0;
  const double x = total_strain / (shear_rate * dt);
  if (!(x < 9.2e18)) return std::numeric_limits<std::int64_t>::max();
  const double nearest = std::round(x);
  if (std::abs(x - nearest) < 1e-9 * x) return static_cast<std::int64_t>(nearest);
  return static_cast<std::int64_t>(std::ceil(x));
}

}  // namespace

// ---- Public interface ---------------------------------------------------------------------------------

std::vector<std::string> config_key_names() {
  std::vector<std::string> names;
  for (const KeySpec& k : kKeys) names.push_back(full_name(k));
  return names;
}

Config parse_config(const std::string& toml_text, const std::string& origin) {
  if (const std::string at = toml_text::unparseable_byte(toml_text); !at.empty())
    throw ConfigError(fmt::format("{}: TOML syntax error at {}",
                                  origin, at));
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error& e) {
    throw ConfigError(
        fmt::format("{}: TOML syntax error: {}", location(origin, e.source().begin), e.description()));
  }

  Config config;
  for (auto&& [section_key, section_node] : root) {
    const std::string section(section_key.str());
    const std::string where = location(origin, section_key.source().begin) + ": ";
    if (!is_section(section)) {
      if (section_node.is_table()) throw ConfigError(where + unknown_section_message(section));
      throw ConfigError(fmt::format("{}unknown top-level key '{}' (every key belongs to a section; allowed "
                                    "sections: {})",
                                    where, section, allowed_sections()));
    }
    const toml::table* table = section_node.as_table();
    if (!table)
      throw ConfigError(fmt::format("{}'{}' must be the table [{}], got {}", where, section, section,
                                    describe(section_node)));
    for (auto&& [key, node] : *table) {
      const KeySpec* spec = find_key(section, key.str());
      if (!spec)
        throw ConfigError(location(origin, key.source().begin) + ": " + unknown_key_message(section, key.str()));
      assign(spec->field(config), node, full_name(*spec), location(origin, node.source().begin) + ": ");
    }
  }

  try {
    validate(config);
  } catch (const ConfigError& e) {
    throw ConfigError(origin + ": " + e.what());
  }
  return config;
}

Config load_config_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(fmt::format("cannot open input file '{}'", path));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ConfigError(fmt::format("cannot read input file '{}'", path));
  return parse_config(text.str(), path);
}

Config default_config() { return parse_config(build::default_toml, "embedded default input"); }

void apply_overrides(Config& config, const std::vector<std::string>& overrides) {
  for (const std::string& item : overrides) {
    const std::string where = fmt::format("override '{}': ", item);
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw ConfigError(where + "expected the form section.key=value");
    const std::string key = trim(std::string_view(item).substr(0, eq));
    const std::string value = trim(std::string_view(item).substr(eq + 1));

    const auto dot = key.find('.');
    if (dot == std::string::npos)
      throw ConfigError(fmt::format("{}key '{}' is not of the form section.key (allowed sections: {})", where,
                                    key, allowed_sections()));
    const std::string section = key.substr(0, dot), name = key.substr(dot + 1);
    if (!is_section(section)) throw ConfigError(where + unknown_section_message(section));
    const KeySpec* spec = find_key(section, name);
    if (!spec) throw ConfigError(where + unknown_key_message(section, name));
    const FieldRef field = spec->field(config);

    // A string key takes any value that is not a quoted TOML string literally (output.file=out/run.h5).
    if (auto s = std::get_if<std::string*>(&field); s && value.rfind('"', 0) != 0 && value.rfind('\'', 0) != 0) {
      **s = value;
      continue;
    }
    if (value.empty()) throw ConfigError(where + "missing value after '='");

    // Otherwise the value is read as the right-hand side of a TOML key/value pair.
    toml::table parsed;
    if (!toml_text::unparseable_byte(value).empty())
      throw ConfigError(fmt::format("{}'{}' is not a valid TOML value (a control character, or a non-ASCII one outside a string); key "
                                    "'{}' expects {}",
                                    where, value, full_name(*spec), expected_type(field)));
    try {
      const std::string text = "value = " + value;
      parsed = toml::parse(text, std::string_view("override"));
    } catch (const toml::parse_error& e) {
      throw ConfigError(fmt::format("{}'{}' is not a valid TOML value ({}); key '{}' expects {}", where, value,
                                    e.description(), full_name(*spec), expected_type(field)));
    }
    const toml::node* node = parsed.get("value");
    if (parsed.size() != 1 || !node)  // e.g. a value with an embedded newline and a second key
      throw ConfigError(fmt::format("{}'{}' is not a single TOML value", where, value));
    assign(field, *node, full_name(*spec), where);
  }
}

void validate(const Config& c) {
  // Every double must be finite; checked first so that range messages never see nan.
  {
    Config copy = c;  // KeySpec::field wants a mutable Config; only read here
    for (const KeySpec& k : kKeys) {
      const FieldRef field = k.field(copy);
      if (auto p = std::get_if<double*>(&field); p && !std::isfinite(**p))
        throw ConfigError(fmt::format("{} = {} is not a finite number", full_name(k), toml_float(**p)));
    }
  }

  const ParticlesConfig& p = c.particles;
  require(p.n_per_side >= 3 && p.n_per_side <= 200, "particles.n_per_side", p.n_per_side, "integer in [3, 200]");
  require(p.spacing > 0 && p.spacing <= 1.0, "particles.spacing", p.spacing, "0 < spacing <= 1 m");
  require(p.h_over_s > 0 && p.h_over_s <= 3.0, "particles.h_over_s", p.h_over_s, "(0, 3]");

  const FluidConfig& f = c.fluid;
  require(f.rho0 > 0, "fluid.rho0", f.rho0, "> 0 kg/m^3");
  require(f.eos_exponent >= 1 && f.eos_exponent <= 15, "fluid.eos_exponent", f.eos_exponent, "[1, 15]");
  require(f.B > 0, "fluid.B", f.B, "> 0 Pa");
  require(f.eta0 >= 0, "fluid.eta0", f.eta0, ">= 0 Pa s");
  require(f.xi > 0, "fluid.xi", f.xi, "> 0");
  require(f.epsilon > 0 && f.epsilon <= 1, "fluid.epsilon", f.epsilon, "(0, 1]");
  // The names of the pair model's registry (kernels/pair_model.hpp; a test holds the two lists equal).
  if (f.kernel != "cubic_spline" && f.kernel != "wendland_c2")
    throw ConfigError(fmt::format("fluid.kernel = {} is not allowed: use \"cubic_spline\" or \"wendland_c2\"",
                                  toml_string(f.kernel)));
  if (f.viscosity != "cleary" && f.viscosity != "morris")
    throw ConfigError(fmt::format("fluid.viscosity = {} is not allowed: use \"cleary\" or \"morris\"",
                                  toml_string(f.viscosity)));

  const ShearConfig& sh = c.shear;
  require(sh.shear_rate >= 0, "shear.shear_rate", sh.shear_rate, ">= 0 1/s");
  require(sh.total_strain > 0 && sh.total_strain <= 1e6, "shear.total_strain", sh.total_strain, "(0, 1e6]");
  require(sh.pre_strain >= 0 && sh.pre_strain <= 1e6, "shear.pre_strain", sh.pre_strain, "[0, 1e6]");

  const PackingConfig& pk = c.packing;
  if (pk.start != "lattice" && pk.start != "random")
    throw ConfigError(fmt::format("packing.start = {} is not allowed: use \"lattice\" or \"random\"",
                                  toml_string(pk.start)));
  require(pk.perturbation >= 0 && pk.perturbation <= 0.5, "packing.perturbation", pk.perturbation, "[0, 0.5]");
  if (pk.start == "random" && pk.perturbation != 0.0)
    throw ConfigError(fmt::format("packing.perturbation = {} applies to packing.start = \"lattice\" only; a random "
                                  "start has no lattice to perturb (set it to 0)",
                                  toml_float(pk.perturbation)));
  require(pk.seed >= 0, "packing.seed", pk.seed, ">= 0");
  require(pk.tolerance > 0 && pk.tolerance < 1, "packing.tolerance", pk.tolerance, "(0, 1)");
  require(pk.max_steps >= 1 && pk.max_steps <= 1000000000, "packing.max_steps", pk.max_steps, "[1, 1e9]");

  const OutputConfig& o = c.output;
  if (o.file.empty()) throw ConfigError("output.file must not be empty");
  if (!is_valid_utf8(o.file)) throw ConfigError("output.file is not valid UTF-8");
  require(o.sample_every >= 1, "output.sample_every", o.sample_every, ">= 1");
  require(o.snapshot_every >= 0, "output.snapshot_every", o.snapshot_every, ">= 0 (0: first and last state only)");
  require(o.structure_every >= 0, "output.structure_every", o.structure_every, ">= 0 (0: 20 samples per run)");
  require(o.checkpoint_every >= 0, "output.checkpoint_every", o.checkpoint_every, ">= 0 (0: by output.checkpoint_seconds only)");
  require(o.checkpoint_seconds >= 0.0 && o.checkpoint_seconds <= 1.0e9, "output.checkpoint_seconds", o.checkpoint_seconds,
          "in [0, 1e9] (0: by output.checkpoint_every only)");

  require(c.run.step_limit >= 1, "run.step_limit", c.run.step_limit, ">= 1");
  require(c.run.neighbor_skin >= 0 && c.run.neighbor_skin <= 1, "run.neighbor_skin", c.run.neighbor_skin,
          "[0, 1] (in units of h; 0: rebuild the neighbour list every step)");
  if (c.run.reorder != "auto" && c.run.reorder != "cells" && c.run.reorder != "never")
    throw ConfigError(fmt::format("run.reorder = {} is not allowed: use \"auto\", \"cells\" or \"never\"",
                                  toml_string(c.run.reorder)));
  if (c.run.pair_list != "auto" && c.run.pair_list != "half" && c.run.pair_list != "full")
    throw ConfigError(fmt::format("run.pair_list = {} is not allowed: use \"auto\", \"half\" or \"full\"",
                                  toml_string(c.run.pair_list)));
  require(c.run.min_window_samples >= 2 && c.run.min_window_samples <= 1000000000, "run.min_window_samples",
          c.run.min_window_samples, "[2, 1e9]");

  // Cross-key: the Lees-Edwards minimum image convention needs the kernel support 2h below half the box,
  // 2h < L/2, i.e. 2 h_over_s < n_per_side / 2 in units of s.
  const double support = 2.0 * p.h_over_s, half_box = 0.5 * static_cast<double>(p.n_per_side);
  if (!(support < half_box))
    throw ConfigError(fmt::format(
        "the Lees-Edwards minimum image needs 2h < L/2, i.e. 2*particles.h_over_s < particles.n_per_side/2, "
        "but 2*{} = {} is not below {}/2 = {} (increase particles.n_per_side or decrease particles.h_over_s)",
        toml_float(p.h_over_s), toml_float(support), p.n_per_side, toml_float(half_box)));

  check_method_range(c);
}

void check_method_range(const Config& c) {
  const double rate = c.shear.shear_rate;
  if (!(rate > 0)) return;  // no run length: `run` refuses it with its own message
  const Derived d = derive(c);
  if (!(d.Ma <= kMaxMach))
    throw ConfigError(fmt::format(
        "Ma = shear_rate s / c = {:.4g} is outside the method's range (Ma <= {}; the paper's Table 1 reaches 0.06): "
        "weakly compressible SPH needs the flow slow against the sound speed c = sqrt(eos_exponent B / rho0) = "
        "{:.4g} m/s. Lower shear.shear_rate or particles.spacing, or raise fluid.B",
        d.Ma, kMaxMach, d.sound_speed));
  const double per_step = rate * d.dt;
  if (!(per_step <= kMaxStrainPerStep))
    throw ConfigError(fmt::format(
        "one time step (dt = {:.4g} s) shears the cell by shear_rate dt = {:.4g}, above the method's {} (the "
        "paper's Table 1 reaches 0.015): the run would reach strain {:g} in {} steps. Lower shear.shear_rate, or "
        "raise fluid.B (a smaller acoustic dt)",
        d.dt, per_step, kMaxStrainPerStep, c.shear.pre_strain + c.shear.total_strain, d.n_steps));
  // Samples in the averaging window [pre_strain + total_strain/2, pre_strain + total_strain].
  const double window_steps = 0.5 * c.shear.total_strain / per_step;
  const double samples = std::floor(window_steps / static_cast<double>(c.output.sample_every));
  if (samples < static_cast<double>(c.run.min_window_samples))
    throw ConfigError(fmt::format(
        "the averaging window (strain {:g}..{:g}, about {:.0f} steps) holds about {:.0f} stress samples at "
        "output.sample_every = {}, fewer than run.min_window_samples = {}: its averages and errors would not mean "
        "much. Raise shear.total_strain, lower output.sample_every, or lower run.min_window_samples",
        c.shear.pre_strain + 0.5 * c.shear.total_strain, c.shear.pre_strain + c.shear.total_strain, window_steps,
        samples, c.output.sample_every, c.run.min_window_samples));
}

double effective_neighbor_skin(const Config& c) {
  // One image per pair within the list range needs (2 + skin) h < L/2: skin < (L/2)/h - 2, kept 1 % clear.
  const double room = 0.5 * static_cast<double>(c.particles.n_per_side) / c.particles.h_over_s - 2.0;
  return std::max(0.0, std::min(c.run.neighbor_skin, 0.99 * room));
}

bool uses_reorder(const Config& c, bool host_backend) {
  if (c.run.reorder == "cells") return true;
  if (c.run.reorder == "never") return false;
  return !host_backend;
}

bool uses_half_list(const Config& c, bool host_backend) {
  if (c.run.pair_list == "half") return true;
  if (c.run.pair_list == "full") return false;
  return host_backend;
}

std::string to_toml(const Config& config) {
  Config copy = config;  // KeySpec::field wants a mutable Config; only read here
  std::string out = "# sphshear configuration (resolved: every key, defaults included)\n";
  const char* current = nullptr;
  for (const KeySpec& k : kKeys) {
    if (!current || std::string_view(current) != k.section) {
      out += fmt::format("{}[{}]\n", current ? "\n" : "", k.section);
      current = k.section;
    }
    const FieldRef field = k.field(copy);
    std::string value;
    if (auto p = std::get_if<double*>(&field)) value = toml_float(**p);
    else if (auto p = std::get_if<std::int64_t*>(&field)) value = fmt::format("{}", **p);
    else if (auto p = std::get_if<bool*>(&field)) value = **p ? "true" : "false";
    else if (auto p = std::get_if<std::string*>(&field)) value = toml_string(**p);
    out += fmt::format("{} = {}\n", k.name, value);
  }
  return out;
}

Derived derive(const Config& c) {
  const double n = static_cast<double>(c.particles.n_per_side);
  const FluidConfig& f = c.fluid;
  const double rate = c.shear.shear_rate;

  Derived d{};
  d.s = c.particles.spacing;
  d.h = c.particles.h_over_s * d.s;
  d.L = n * d.s;
  d.volume = d.L * d.L * d.L;
  d.n_particles = c.particles.n_per_side * c.particles.n_per_side * c.particles.n_per_side;
  d.mass = f.rho0 * d.s * d.s * d.s;
  d.sound_speed = std::sqrt(f.eos_exponent * f.B / f.rho0);

  // Acoustic (CFL) limit and, with viscosity, the viscous diffusion limit.
  d.dt = 0.25 * d.h / d.sound_speed;
  if (f.eta0 > 0) d.dt = std::min(d.dt, 0.05 * d.h * d.h * f.rho0 / f.eta0);
  d.n_steps = steps_for_strain(c.shear.pre_strain + c.shear.total_strain, rate, d.dt);

  const double inf = std::numeric_limits<double>::infinity();
  d.Re = f.eta0 > 0 ? f.rho0 * rate * d.s * d.s / f.eta0 : inf;
  d.Ma = rate * d.s / d.sound_speed;
  d.Re_system = f.eta0 > 0 ? f.rho0 * rate * d.L * d.L / f.eta0 : inf;
  d.Sigma_inert = f.rho0 * rate * rate * d.s * d.s;
  d.Sigma_shear = rate * f.eta0;
  d.Sigma_stiff = f.eos_exponent * f.B;
  return d;
}

}  // namespace sph

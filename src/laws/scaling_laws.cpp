// The fitted scaling laws as data (laws/scaling_laws.hpp): their TOML form and the readers of it and of an
// analysis file.
#include "laws/scaling_laws.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "io/config.hpp"
#include "io/h5io.hpp"
#include "io/toml_text.hpp"
#include "sphshear_reference_laws.hpp"

namespace sph {

const char* const reference_laws_origin = "embedded reference laws (inputs/reference-laws.toml)";

const std::vector<std::string>& law_covariance_parameters(const std::string& law) {
  for (const laws::LawInfo& l : laws::all())
    if (l.key == law) return l.parameters;
  throw std::invalid_argument(fmt::format("law_covariance_parameters: '{}' is not one of eq16, eq17, eq18, eq19", law));
}

const std::vector<ScalingLawFields>& scaling_law_fields() {
  using S = ScalingLaws;
  using laws::Law;
  static const std::vector<ScalingLawFields> fields{
      {Law::eq16, &S::has_eq16, &S::eq16_fit, {&S::k}, {&S::k_stderr}},
      {Law::eq17, &S::has_eq17, &S::eq17_fit, {&S::a, &S::b}, {&S::a_stderr, &S::b_stderr}},
      {Law::eq18, &S::has_eq18, &S::eq18_fit, {&S::mu_s, &S::I0}, {&S::mu_s_stderr, &S::I0_stderr}},
      {Law::eq19, &S::has_eq19, &S::eq19_fit, {&S::beta_inert, &S::beta_int, &S::m_int, &S::x_c},
       {&S::beta_inert_stderr, &S::beta_int_stderr, &S::m_int_stderr, &S::x_c_stderr}}};
  return fields;
}

void set_measured_points(ScalingLaws& L, const std::vector<double>& x19, const std::vector<double>& p,
                         const std::vector<double>& d) {
  L.x19_min = x19.empty() ? 0.0 : *std::min_element(x19.begin(), x19.end());
  L.x19_max = x19.empty() ? 0.0 : *std::max_element(x19.begin(), x19.end());
  std::vector<std::pair<double, double>> pd;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p[i] > 0 && std::isfinite(d[i])) pd.emplace_back(p[i], d[i]);
  std::sort(pd.begin(), pd.end());
  L.p_points.clear();
  L.diss_points.clear();
  for (const auto& [pp, dd] : pd) {
    L.p_points.push_back(pp);
    L.diss_points.push_back(dd);
  }
}

namespace {

constexpr const char* kLawsSchema = "sphshear-laws/1";
const double kNaN = std::numeric_limits<double>::quiet_NaN();

bool is_hdf5(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in.gcount() == 8 && std::memcmp(sig, "\x89HDF\r\n\x1a\n", 8) == 0;
}

// ---- TOML form: reading ------------------------------------------------------------------------------

std::string where(const std::string& origin, const toml::node& node) {
  const toml::source_position pos = node.source().begin;
  return pos.line == 0 ? origin : fmt::format("{}:{}:{}", origin, pos.line, pos.column);
}

[[noreturn]] void fail(const std::string& message) { throw ConfigError(message); }

// One table of the laws file: rejects keys outside `allowed` (naming them) and reads typed values.
class Reader {
 public:
  Reader(const toml::table& table, std::string name, std::string origin, std::vector<std::string> allowed)
      : t_(table), name_(std::move(name)), origin_(std::move(origin)), allowed_(std::move(allowed)) {
    for (auto&& [key, node] : t_) {
      const std::string k(key.str());
      if (std::find(allowed_.begin(), allowed_.end(), k) == allowed_.end())
        fail(fmt::format("{}: unknown key '{}' in {} (allowed: {})", where(origin_, node), qualified(k), table_name(),
                         join(allowed_)));
    }
  }
  bool has(const char* key) const { return t_.get(key) != nullptr; }
  const toml::node& node(const char* key) const {
    const toml::node* n = t_.get(key);
    if (!n) fail(fmt::format("{}: missing key '{}' in {}", origin_, qualified(key), table_name()));
    return *n;
  }
  double number(const char* key) const {
    const toml::node& n = node(key);
    if (auto v = n.as_floating_point()) return std::isnan(v->get()) ? kNaN : v->get();
    if (auto v = n.as_integer()) return static_cast<double>(v->get());
    fail(fmt::format("{}: key '{}' must be a number", where(origin_, n), qualified(key)));
  }
  std::int64_t integer(const char* key) const {
    const toml::node& n = node(key);
    if (auto v = n.as_integer()) return v->get();
    fail(fmt::format("{}: key '{}' must be an integer", where(origin_, n), qualified(key)));
  }
  bool boolean(const char* key) const {
    const toml::node& n = node(key);
    if (auto v = n.as_boolean()) return v->get();
    fail(fmt::format("{}: key '{}' must be true or false", where(origin_, n), qualified(key)));
  }
  std::string string(const char* key) const {
    const toml::node& n = node(key);
    if (auto v = n.as_string()) return v->get();
    fail(fmt::format("{}: key '{}' must be a string", where(origin_, n), qualified(key)));
  }
  std::vector<double> numbers(const char* key) const {
    const toml::node& n = node(key);
    const toml::array* arr = n.as_array();
    if (!arr) fail(fmt::format("{}: key '{}' must be an array of numbers", where(origin_, n), qualified(key)));
    std::vector<double> out;
    for (const toml::node& e : *arr) {
      if (auto v = e.as_floating_point()) out.push_back(std::isnan(v->get()) ? kNaN : v->get());
      else if (auto v = e.as_integer()) out.push_back(static_cast<double>(v->get()));
      else fail(fmt::format("{}: key '{}' must be an array of numbers", where(origin_, e), qualified(key)));
    }
    return out;
  }
  std::vector<std::string> strings(const char* key) const {
    const toml::node& n = node(key);
    const toml::array* arr = n.as_array();
    if (!arr) fail(fmt::format("{}: key '{}' must be an array of strings", where(origin_, n), qualified(key)));
    std::vector<std::string> out;
    for (const toml::node& e : *arr) {
      if (auto v = e.as_string()) out.push_back(v->get());
      else fail(fmt::format("{}: key '{}' must be an array of strings", where(origin_, e), qualified(key)));
    }
    return out;
  }
  // An n x n matrix written as n rows of n numbers ([[...], [...]]), returned row-major.
  std::vector<double> matrix(const char* key, std::size_t n) const {
    const toml::node& m = node(key);
    const toml::array* rows = m.as_array();
    const std::string shape = fmt::format("an array of {} rows of {} numbers", n, n);
    if (!rows || rows->size() != n) fail(fmt::format("{}: key '{}' must be {}", where(origin_, m), qualified(key), shape));
    std::vector<double> out;
    for (const toml::node& row : *rows) {
      const toml::array* r = row.as_array();
      if (!r || r->size() != n) fail(fmt::format("{}: key '{}' must be {}", where(origin_, row), qualified(key), shape));
      for (const toml::node& e : *r) {
        if (auto v = e.as_floating_point()) out.push_back(std::isnan(v->get()) ? kNaN : v->get());
        else if (auto v = e.as_integer()) out.push_back(static_cast<double>(v->get()));
        else fail(fmt::format("{}: key '{}' must be {}", where(origin_, e), qualified(key), shape));
      }
    }
    return out;
  }

 private:
  std::string qualified(const std::string& key) const { return name_.empty() ? key : name_ + "." + key; }
  std::string table_name() const { return name_.empty() ? "the top level" : "[" + name_ + "]"; }
  static std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
    return s;
  }
  const toml::table& t_;
  std::string name_, origin_;
  std::vector<std::string> allowed_;
};

const toml::table& table_of(const toml::table& root, const char* name, const std::string& origin) {
  const toml::node* n = root.get(name);
  if (!n) fail(fmt::format("{}: missing table [{}]", origin, name));
  const toml::table* t = n->as_table();
  if (!t) fail(fmt::format("{}: '{}' must be the table [{}]", where(origin, *n), name, name));
  return *t;
}

// The names as one string: "beta_inert, beta_int, m_int".
std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// A covariance matrix read from a file: symmetric (as fits.cpp makes it; NaN matches NaN). Returns the entry
// that is not, or "" if it is.
std::string asymmetry(const std::vector<double>& c, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      const double a = c[i * n + j], b = c[j * n + i];
      if (!(a == b || (std::isnan(a) && std::isnan(b))))
        return fmt::format("entry ({}, {}) = {} but ({}, {}) = {}", i, j, toml_text::number(a), j, i,
                           toml_text::number(b));
    }
  return "";
}

// A law table: fitted = true with its parameters (value and _stderr), fit statistics and, optionally (older
// files lack them), covariance_parameters and covariance; or fitted = false with a note and nothing else.
// Reads it into L (the parameters only when it is fitted) and returns whether the law is present.
bool read_law(const toml::table& root, const ScalingLawFields& law, ScalingLaws& L, const std::string& origin) {
  const char* name = laws::info(law.law).key.c_str();
  LawFitInfo& info = L.*law.fit;
  const toml::table& t = table_of(root, name, origin);
  const toml::node* f = t.get("fitted");
  if (!f || !f->as_boolean()) fail(fmt::format("{}: [{}] needs fitted = true or false", origin, name));
  if (!f->as_boolean()->get()) {
    const Reader r(t, name, origin, {"fitted", "note"});
    info = LawFitInfo{};
    info.note = r.has("note") ? r.string("note") : std::string();
    return false;
  }
  const std::vector<std::string> keys = laws::parameter_names(laws::info(law.law));
  std::vector<std::string> allowed{"fitted", "n_points", "dof", "chi2", "p_value", "covariance_parameters", "covariance"};
  for (const std::string& key : keys) {
    allowed.push_back(key);
    allowed.push_back(key + "_stderr");
  }
  const Reader r(t, name, origin, allowed);
  std::vector<double> value, err;
  for (const std::string& key : keys) {
    value.push_back(r.number(key.c_str()));
    err.push_back(r.number((key + "_stderr").c_str()));
  }
  info = LawFitInfo{};
  info.n_points = r.integer("n_points");
  info.dof = r.integer("dof");
  info.chi2 = r.number("chi2");
  info.p_value = r.number("p_value");
  // The covariance is optional (older files lack it); when present, its parameter order must be the law's.
  if (r.has("covariance") || r.has("covariance_parameters")) {
    const std::vector<std::string>& expected = law_covariance_parameters(name);
    if (!r.has("covariance_parameters"))
      fail(fmt::format("{}: [{}] has covariance but no covariance_parameters (expected [{}])", origin, name,
                       joined(expected)));
    if (!r.has("covariance"))
      fail(fmt::format("{}: [{}] has covariance_parameters but no covariance", origin, name));
    const std::vector<std::string> order = r.strings("covariance_parameters");
    if (order != expected)
      fail(fmt::format("{}: {}.covariance_parameters = [{}] must be [{}] (the order of the fit)",
                       where(origin, r.node("covariance_parameters")), name, joined(order), joined(expected)));
    info.covariance = r.matrix("covariance", expected.size());
    const std::string bad = asymmetry(info.covariance, expected.size());
    if (!bad.empty())
      fail(fmt::format("{}: {}.covariance is not symmetric: {}", where(origin, r.node("covariance")), name, bad));
  }
  for (std::size_t j = 0; j < keys.size(); ++j) {
    L.*law.value[j] = value[j];
    L.*law.stderr_[j] = err[j];
  }
  return true;
}

// ---- TOML form: writing ------------------------------------------------------------------------------

using toml_text::number;
using toml_text::quoted;

// A law table, headed by the law ("[eq19]  # P_tot/Sigma_stiff = ..., x = Ma/Re^(1/2); x_c: crossover").
void write_law(std::ostringstream& out, const ScalingLawFields& law, const ScalingLaws& L) {
  const laws::LawInfo& about = laws::info(law.law);
  const char* name = about.key.c_str();
  const LawFitInfo& info = L.*law.fit;
  std::string comment = laws::statement(about);
  for (const laws::DerivedParameter& d : about.derived) comment += fmt::format("; {}: {}", d.name, d.meaning);
  out << fmt::format("\n[{}]  # {}\n", name, comment);
  if (!(L.*law.present)) {
    out << "fitted = false\n";
    if (!info.note.empty()) out << "note = " << quoted(info.note) << "\n";
    return;
  }
  out << "fitted = true\n";
  const std::vector<std::string> keys = laws::parameter_names(about);
  for (std::size_t j = 0; j < keys.size(); ++j)
    out << fmt::format("{} = {}\n{}_stderr = {}\n", keys[j], number(L.*law.value[j]), keys[j], number(L.*law.stderr_[j]));
  out << fmt::format("n_points = {}\ndof = {}\nchi2 = {}\np_value = {}\n", info.n_points, info.dof, number(info.chi2),
                     number(info.p_value));
  if (info.covariance.empty()) return;
  const std::vector<std::string>& order = law_covariance_parameters(name);
  const std::size_t n = order.size();
  if (info.covariance.size() != n * n)
    throw std::invalid_argument(fmt::format("scaling_laws_to_toml: the covariance of {} has {} entries, expected {} x {}",
                                            name, info.covariance.size(), n, n));
  out << "covariance_parameters = [";
  for (std::size_t i = 0; i < n; ++i) out << (i ? ", " : "") << quoted(order[i]);
  out << "]\ncovariance = [  # scaled by chi2/dof like the _stderr values (their squares are the diagonal)\n";
  for (std::size_t i = 0; i < n; ++i) {
    out << "  [";
    for (std::size_t j = 0; j < n; ++j) out << (j ? ", " : "") << number(info.covariance[i * n + j]);
    out << "],\n";
  }
  out << "]\n";
}

std::string numbers(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + number(v[i]);
  return s + "]";
}

}  // namespace
std::string scaling_laws_to_toml(const ScalingLaws& L) {
  std::ostringstream out;
  out << "# sphshear scaling laws: the fits of `sphshear analyze` (docs/analysis.md), read by `sphshear predict`.\n"
         "# Standard errors (_stderr) are scaled by sqrt(chi2/dof), the covariance of each law's parameters (in the\n"
         "# order of covariance_parameters) by chi2/dof; a law with fitted = false was not fitted (note says why) and\n"
         "# predict does not use it.\n";
  out << "schema = " << quoted(kLawsSchema) << "\n";
  out << "source = " << quoted(L.source) << "\n";
  for (const ScalingLawFields& law : scaling_law_fields()) write_law(out, law, L);
  out << "\n[threshold]  # S_diss/Sigma_shear within 0.5 % of 1 below P_tot/Sigma_stiff = value (nan unless bracketed)\n";
  out << fmt::format("status = {}\nvalue = {}\nlower = {}\nupper = {}\n", quoted(L.threshold_status),
                     number(L.threshold), number(L.threshold_lower), number(L.threshold_upper));
  out << "\n[points]  # the analysed points: range of Ma/Re^(1/2); (P_tot/Sigma_stiff, S_diss/Sigma_shear - 1) by pressure\n";
  out << fmt::format("x19_min = {}\nx19_max = {}\n", number(L.x19_min), number(L.x19_max));
  out << "p_points = " << numbers(L.p_points) << "\n";
  out << "diss_points = " << numbers(L.diss_points) << "\n";
  return out.str();
}

ScalingLaws parse_scaling_laws(const std::string& text, const std::string& origin) {
  if (const std::string at = toml_text::unparseable_byte(text); !at.empty())
    fail(fmt::format("{}: TOML syntax error at {}", origin, at));
  toml::table root;
  try {
    root = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    const toml::source_position pos = e.source().begin;
    fail(fmt::format("{}:{}:{}: TOML syntax error: {}", origin, pos.line, pos.column, e.description()));
  }
  std::vector<std::string> tables{"schema", "source"};
  for (const laws::LawInfo& law : laws::all()) tables.push_back(law.key);
  tables.insert(tables.end(), {"threshold", "points"});
  const Reader top(root, "", origin, tables);
  if (top.string("schema") != kLawsSchema)
    fail(fmt::format("{}: schema = \"{}\" is not {}", origin, top.string("schema"), kLawsSchema));
  ScalingLaws L;
  L.origin = origin;
  L.source = top.string("source");
  for (const ScalingLawFields& law : scaling_law_fields()) L.*law.present = read_law(root, law, L, origin);
  {
    const Reader t(table_of(root, "threshold", origin), "threshold", origin, {"status", "value", "lower", "upper"});
    L.threshold_status = t.string("status");
    const char* const statuses[] = {"bracketed", "all_within", "none_within", "no_data"};
    if (std::find(std::begin(statuses), std::end(statuses), L.threshold_status) == std::end(statuses))
      fail(fmt::format("{}: threshold.status = \"{}\" is not one of bracketed, all_within, none_within, no_data", origin,
                       L.threshold_status));
    L.threshold = t.number("value");
    L.threshold_lower = t.number("lower");
    L.threshold_upper = t.number("upper");
  }
  {
    const Reader t(table_of(root, "points", origin), "points", origin, {"x19_min", "x19_max", "p_points", "diss_points"});
    L.x19_min = t.number("x19_min");
    L.x19_max = t.number("x19_max");
    L.p_points = t.numbers("p_points");
    L.diss_points = t.numbers("diss_points");
    if (L.p_points.size() != L.diss_points.size())
      fail(fmt::format("{}: points.p_points has {} entries, points.diss_points {}: they must match", origin,
                       L.p_points.size(), L.diss_points.size()));
    for (std::size_t i = 0; i < L.p_points.size(); ++i)
      if (!(L.p_points[i] > 0) || (i > 0 && L.p_points[i] < L.p_points[i - 1]))
        fail(fmt::format("{}: points.p_points must be positive and ascending (entry {} is {})", origin, i,
                         number(L.p_points[i])));
  }
  return L;
}

ScalingLaws load_scaling_laws(const std::string& path) {
  if (!is_hdf5(path)) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw ConfigError(fmt::format("cannot open laws file '{}'", path));
    std::ostringstream text;
    text << in.rdbuf();
    return parse_scaling_laws(text.str(), path);
  }
  const h5::File f = h5::File::open(path);
  if (!f.has_attribute("schema") || f.read_attribute_string("schema") != "sphshear-analysis/1")
    throw std::runtime_error(fmt::format("{} is not an analysis file of `sphshear analyze`", path));
  ScalingLaws L;
  L.origin = path;
  L.source = f.has_attribute("laws_source") ? f.read_attribute_string("laws_source")
                                            : "analysis of " + f.read_attribute_string("source");
  const h5::Group fits = f.open_group("fits");
  // A law's group /fits/eqNN: its parameters (value and _stderr attributes), fit statistics and covariance.
  auto group = [&](const ScalingLawFields& law) {
    const laws::LawInfo& about = laws::info(law.law);
    const char* name = about.key.c_str();
    LawFitInfo& info = L.*law.fit;
    if (!f.is_group(std::string("fits/") + name)) {
      const std::string note = std::string("note_") + name;
      info.note = fits.has_attribute(note) ? fits.read_attribute_string(note) : "not in the analysis file";
      return false;
    }
    const h5::Group g = f.open_group(std::string("fits/") + name);
    const std::vector<std::string> keys = laws::parameter_names(about);
    for (std::size_t j = 0; j < keys.size(); ++j) {
      L.*law.value[j] = g.read_attribute_double(keys[j]);
      L.*law.stderr_[j] = g.read_attribute_double(keys[j] + "_stderr");
    }
    info.n_points = g.read_attribute_int64("n_points");
    info.dof = g.read_attribute_int64("dof");
    info.chi2 = g.read_attribute_double("chi2");
    info.p_value = g.read_attribute_double("p_value");
    // The scaled covariance (n x n, attribute covariance_parameters naming the order), absent in older files.
    if (g.has_attribute("covariance")) {
      const std::vector<std::string>& expected = law_covariance_parameters(name);
      const std::size_t n = expected.size();
      const h5::Shape shape = g.attribute_shape("covariance");
      if (shape != h5::Shape{n, n})
        throw std::runtime_error(fmt::format("{}: /fits/{}/covariance has shape {}, expected ({}, {})", path, name,
                                             h5::describe(shape), n, n));
      const std::string order =
          g.has_attribute("covariance_parameters") ? g.read_attribute_string("covariance_parameters") : "";
      if (order != joined(expected))
        throw std::runtime_error(fmt::format("{}: /fits/{}/covariance_parameters = \"{}\" must be \"{}\"", path, name,
                                             order, joined(expected)));
      info.covariance = g.read_attribute_doubles("covariance");
    }
    return true;
  };
  for (const ScalingLawFields& law : scaling_law_fields()) L.*law.present = group(law);
  if (f.is_group("fits/threshold")) {
    const h5::Group g = f.open_group("fits/threshold");
    L.threshold = g.read_attribute_double("value");
    L.threshold_lower = g.read_attribute_double("lower");
    L.threshold_upper = g.read_attribute_double("upper");
    L.threshold_status = g.read_attribute_string("status");
  }
  set_measured_points(L, f.open_dataset("points/x19").read_doubles(), f.open_dataset("points/P_norm").read_doubles(),
             f.open_dataset("points/diss_dev").read_doubles());
  return L;
}

ScalingLaws reference_scaling_laws() { return parse_scaling_laws(build::reference_laws_toml, reference_laws_origin); }

}  // namespace sph

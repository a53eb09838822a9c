#include "study/predict.hpp"

#include "io/number_format.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "study/analysis.hpp"
#include "io/config.hpp"
#include "io/h5io.hpp"
#include "sphshear_reference_laws.hpp"
#include "io/toml_text.hpp"

namespace sph {

const char* const reference_laws_origin = "embedded reference laws (inputs/reference-laws.toml)";

const std::vector<std::string>& law_covariance_parameters(const std::string& law) {
  static const std::vector<std::string> eq16{"k"}, eq17{"a", "b"}, eq18{"mu_s", "I0"},
      eq19{"beta_inert", "beta_int", "m_int"};
  if (law == "eq16") return eq16;
  if (law == "eq17") return eq17;
  if (law == "eq18") return eq18;
  if (law == "eq19") return eq19;
  throw std::invalid_argument(fmt::format("law_covariance_parameters: '{}' is not one of eq16, eq17, eq18, eq19", law));
}

namespace {

constexpr const char* kLawsSchema = "sphshear-laws/1";
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// The measured (pressure, deviation) pairs usable for interpolation, sorted by pressure.
void set_points(ScalingLaws& L, const std::vector<double>& x19, const std::vector<double>& p,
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

// The fit statistics of a law and the scaled covariance of the parameters predict uses, picked from the fit's
// covariance by name (a fit with more parameters, e.g. Eq. 16 with an intercept, gives the marginal block).
LawFitInfo fit_info(const fit::FitResult& r, int n_used, const char* law) {
  LawFitInfo info;
  info.n_points = n_used;
  info.dof = r.dof;
  info.chi2 = r.chi2;
  info.p_value = r.p_value;
  const std::vector<std::string>& names = law_covariance_parameters(law);
  std::vector<std::size_t> at;
  for (const std::string& name : names) {
    const auto it = std::find(r.names.begin(), r.names.end(), name);
    if (it == r.names.end()) return info;  // not a fit of this law's parameters: no covariance
    at.push_back(static_cast<std::size_t>(it - r.names.begin()));
  }
  const std::size_t m = r.names.size();
  if (r.covariance_scaled.size() != m * m) return info;
  for (const std::size_t i : at)
    for (const std::size_t j : at) info.covariance.push_back(r.covariance_scaled[i * m + j]);
  return info;
}

// The analysis note of an absent law ("Eq. 17: fit did not converge (...); left out" -> "fit did not ...").
std::string absent_note(const Analysis& a, const std::string& law) {
  const std::string prefix = law + ": ";
  for (const std::string& n : a.notes)
    if (n.rfind(prefix, 0) == 0) return n.substr(prefix.size());
  return "not fitted";
}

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
// Returns whether the law is present.
bool read_law(const toml::table& root, const char* name, const std::vector<std::pair<const char*, double*>>& params,
              LawFitInfo& info, const std::string& origin) {
  const toml::table& t = table_of(root, name, origin);
  const toml::node* f = t.get("fitted");
  if (!f || !f->as_boolean()) fail(fmt::format("{}: [{}] needs fitted = true or false", origin, name));
  if (!f->as_boolean()->get()) {
    const Reader r(t, name, origin, {"fitted", "note"});
    info = LawFitInfo{};
    info.note = r.has("note") ? r.string("note") : std::string();
    return false;
  }
  std::vector<std::string> allowed{"fitted", "n_points", "dof", "chi2", "p_value", "covariance_parameters", "covariance"};
  for (const auto& [key, field] : params) {
    allowed.push_back(key);
    allowed.push_back(std::string(key) + "_stderr");
  }
  const Reader r(t, name, origin, allowed);
  for (const auto& [key, field] : params) {
    field[0] = r.number(key);
    field[1] = r.number((std::string(key) + "_stderr").c_str());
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
  return true;
}

// ---- TOML form: writing ------------------------------------------------------------------------------

using toml_text::number;
using toml_text::quoted;

void write_law(std::ostringstream& out, const char* name, const char* comment, bool present,
               const std::vector<std::pair<const char*, const double*>>& params, const LawFitInfo& info) {
  out << fmt::format("\n[{}]  # {}\n", name, comment);
  if (!present) {
    out << "fitted = false\n";
    if (!info.note.empty()) out << "note = " << quoted(info.note) << "\n";
    return;
  }
  out << "fitted = true\n";
  for (const auto& [key, field] : params)
    out << fmt::format("{} = {}\n{}_stderr = {}\n", key, number(field[0]), key, number(field[1]));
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

ScalingLaws scaling_laws_from_analysis(const Analysis& a, const std::string& source) {
  ScalingLaws L;
  L.source = source;
  L.has_eq16 = a.eq16.has_value();
  if (a.eq16) {
    L.k = a.eq16->k.value;
    L.k_stderr = a.eq16->k.stderr_;
    L.eq16_fit = fit_info(a.eq16->fit, a.eq16->n_used, "eq16");
  } else {
    L.eq16_fit.note = absent_note(a, "Eq. 16");
  }
  L.has_eq17 = a.eq17.has_value();
  if (a.eq17) {
    L.a = a.eq17->a.value;
    L.a_stderr = a.eq17->a.stderr_;
    L.b = a.eq17->b.value;
    L.b_stderr = a.eq17->b.stderr_;
    L.eq17_fit = fit_info(a.eq17->fit, a.eq17->n_used, "eq17");
  } else {
    L.eq17_fit.note = absent_note(a, "Eq. 17");
  }
  L.has_eq18 = a.eq18.has_value();
  if (a.eq18) {
    L.mu_s = a.eq18->mu_s.value;
    L.mu_s_stderr = a.eq18->mu_s.stderr_;
    L.I0 = a.eq18->I0.value;
    L.I0_stderr = a.eq18->I0.stderr_;
    L.eq18_fit = fit_info(a.eq18->fit, a.eq18->n_used, "eq18");
  } else {
    L.eq18_fit.note = absent_note(a, "Eq. 18");
  }
  L.has_eq19 = a.eq19.has_value();
  if (a.eq19) {
    L.beta_inert = a.eq19->beta_inert.value;
    L.beta_inert_stderr = a.eq19->beta_inert.stderr_;
    L.beta_int = a.eq19->beta_int.value;
    L.beta_int_stderr = a.eq19->beta_int.stderr_;
    L.m_int = a.eq19->m_int.value;
    L.m_int_stderr = a.eq19->m_int.stderr_;
    L.x_c = a.eq19->x_c.value;
    L.x_c_stderr = a.eq19->x_c.stderr_;
    L.eq19_fit = fit_info(a.eq19->fit, a.eq19->n_used, "eq19");
  } else {
    L.eq19_fit.note = absent_note(a, "Eq. 19");
  }
  L.threshold = a.threshold.threshold;
  L.threshold_lower = a.threshold.lower;
  L.threshold_upper = a.threshold.upper;
  L.threshold_status = fit::to_string(a.threshold.status);
  std::vector<double> x19, p, d;
  for (const AnalysisPoint& q : a.points) {
    x19.push_back(q.x19);
    p.push_back(q.P_norm);
    d.push_back(q.diss_dev);
  }
  set_points(L, x19, p, d);
  return L;
}

std::string scaling_laws_to_toml(const ScalingLaws& L) {
  std::ostringstream out;
  out << "# sphshear scaling laws: the fits of `sphshear analyze` (docs/analysis.md), read by `sphshear predict`.\n"
         "# Standard errors (_stderr) are scaled by sqrt(chi2/dof), the covariance of each law's parameters (in the\n"
         "# order of covariance_parameters) by chi2/dof; a law with fitted = false was not fitted (note says why) and\n"
         "# predict does not use it.\n";
  out << "schema = " << quoted(kLawsSchema) << "\n";
  out << "source = " << quoted(L.source) << "\n";
  write_law(out, "eq16", "P_tot/Sigma_stiff = k (rho/rho0 - 1)", L.has_eq16, {{"k", &L.k}}, L.eq16_fit);
  write_law(out, "eq17", "|S_kin|/Sigma_shear = a (Re/I)^b", L.has_eq17, {{"a", &L.a}, {"b", &L.b}}, L.eq17_fit);
  write_law(out, "eq18", "S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1), J = P_tot/Sigma_stiff", L.has_eq18,
            {{"mu_s", &L.mu_s}, {"I0", &L.I0}}, L.eq18_fit);
  write_law(out, "eq19",
            "P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1, x = Ma/Re^(1/2); x_c: crossover",
            L.has_eq19, {{"beta_inert", &L.beta_inert}, {"beta_int", &L.beta_int}, {"m_int", &L.m_int}, {"x_c", &L.x_c}},
            L.eq19_fit);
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
  const Reader top(root, "", origin, {"schema", "source", "eq16", "eq17", "eq18", "eq19", "threshold", "points"});
  if (top.string("schema") != kLawsSchema)
    fail(fmt::format("{}: schema = \"{}\" is not {}", origin, top.string("schema"), kLawsSchema));
  ScalingLaws L;
  L.origin = origin;
  L.source = top.string("source");
  double k[2], a[2], b[2], mu_s[2], I0[2], bi[2], bn[2], m[2], xc[2];
  L.has_eq16 = read_law(root, "eq16", {{"k", k}}, L.eq16_fit, origin);
  if (L.has_eq16) std::tie(L.k, L.k_stderr) = std::make_pair(k[0], k[1]);
  L.has_eq17 = read_law(root, "eq17", {{"a", a}, {"b", b}}, L.eq17_fit, origin);
  if (L.has_eq17) {
    std::tie(L.a, L.a_stderr) = std::make_pair(a[0], a[1]);
    std::tie(L.b, L.b_stderr) = std::make_pair(b[0], b[1]);
  }
  L.has_eq18 = read_law(root, "eq18", {{"mu_s", mu_s}, {"I0", I0}}, L.eq18_fit, origin);
  if (L.has_eq18) {
    std::tie(L.mu_s, L.mu_s_stderr) = std::make_pair(mu_s[0], mu_s[1]);
    std::tie(L.I0, L.I0_stderr) = std::make_pair(I0[0], I0[1]);
  }
  L.has_eq19 = read_law(root, "eq19", {{"beta_inert", bi}, {"beta_int", bn}, {"m_int", m}, {"x_c", xc}},
                        L.eq19_fit, origin);
  if (L.has_eq19) {
    std::tie(L.beta_inert, L.beta_inert_stderr) = std::make_pair(bi[0], bi[1]);
    std::tie(L.beta_int, L.beta_int_stderr) = std::make_pair(bn[0], bn[1]);
    std::tie(L.m_int, L.m_int_stderr) = std::make_pair(m[0], m[1]);
    std::tie(L.x_c, L.x_c_stderr) = std::make_pair(xc[0], xc[1]);
  }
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
  auto group = [&](const char* name, LawFitInfo& info, auto&& read) {
    if (!f.is_group(std::string("fits/") + name)) {
      const std::string note = std::string("note_") + name;
      info.note = fits.has_attribute(note) ? fits.read_attribute_string(note) : "not in the analysis file";
      return false;
    }
    const h5::Group g = f.open_group(std::string("fits/") + name);
    read(g);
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
  auto param = [](const h5::Group& g, const char* name, double& value, double& err) {
    value = g.read_attribute_double(name);
    err = g.read_attribute_double(std::string(name) + "_stderr");
  };
  L.has_eq16 = group("eq16", L.eq16_fit, [&](const h5::Group& g) { param(g, "k", L.k, L.k_stderr); });
  L.has_eq17 = group("eq17", L.eq17_fit, [&](const h5::Group& g) {
    param(g, "a", L.a, L.a_stderr);
    param(g, "b", L.b, L.b_stderr);
  });
  L.has_eq18 = group("eq18", L.eq18_fit, [&](const h5::Group& g) {
    param(g, "mu_s", L.mu_s, L.mu_s_stderr);
    param(g, "I0", L.I0, L.I0_stderr);
  });
  L.has_eq19 = group("eq19", L.eq19_fit, [&](const h5::Group& g) {
    param(g, "beta_inert", L.beta_inert, L.beta_inert_stderr);
    param(g, "beta_int", L.beta_int, L.beta_int_stderr);
    param(g, "m_int", L.m_int, L.m_int_stderr);
    param(g, "x_c", L.x_c, L.x_c_stderr);
  });
  if (f.is_group("fits/threshold")) {
    const h5::Group g = f.open_group("fits/threshold");
    L.threshold = g.read_attribute_double("value");
    L.threshold_lower = g.read_attribute_double("lower");
    L.threshold_upper = g.read_attribute_double("upper");
    L.threshold_status = g.read_attribute_string("status");
  }
  set_points(L, f.open_dataset("points/x19").read_doubles(), f.open_dataset("points/P_norm").read_doubles(),
             f.open_dataset("points/diss_dev").read_doubles());
  return L;
}

ScalingLaws reference_scaling_laws() { return parse_scaling_laws(build::reference_laws_toml, reference_laws_origin); }

namespace {

// The quantities predicted from the laws at fixed Re and Ma, and the laws each one uses (bit 16 .. 19 - 16).
enum Quantity { kPNorm, kDensity, kI, kPotRatio, kEtaPot, kEtaKin, kQuantities };
using LawValues = std::array<double, kQuantities>;
constexpr unsigned kEq16 = 1u, kEq17 = 2u, kEq18 = 4u, kEq19 = 8u;
constexpr unsigned kUses[kQuantities] = {kEq19, kEq19 | kEq16, kEq19, kEq19 | kEq18, kEq19 | kEq18, kEq19 | kEq17};

LawValues evaluate_laws(const ScalingLaws& L, double Re, double Ma) {
  LawValues v;
  v.fill(kNaN);
  const double x = Ma / std::sqrt(Re);
  if (L.has_eq19) {
    v[kPNorm] = 1.0 / (1.0 / (L.beta_inert * x * x) + 1.0 / (L.beta_int * std::pow(x, L.m_int)));
    v[kI] = Ma / std::sqrt(v[kPNorm]);
  }
  if (L.has_eq16) v[kDensity] = v[kPNorm] / L.k;
  if (L.has_eq18) v[kPotRatio] = L.mu_s + (1.0 - L.mu_s) / (L.I0 / v[kPNorm] + 1.0);
  // S_pot/Sigma_shear = (S_pot/P_tot) (P_tot/Sigma_stiff) (Sigma_stiff/Sigma_shear), Sigma_stiff/Sigma_shear = Re/Ma^2.
  v[kEtaPot] = v[kPotRatio] * v[kPNorm] * Re / (Ma * Ma);
  if (L.has_eq17) v[kEtaKin] = L.a * std::pow(Re / v[kI], L.b);
  return v;
}

// Where each law's parameters live in ScalingLaws, in the order of law_covariance_parameters().
struct LawParameters {
  const char* key;    // "eq19"
  const char* label;  // "Eq. 19"
  unsigned bit;
  bool ScalingLaws::*present;
  LawFitInfo ScalingLaws::*info;
  std::vector<double ScalingLaws::*> value, stderr_;
};
const std::vector<LawParameters>& law_parameters() {
  using S = ScalingLaws;
  static const std::vector<LawParameters> laws{
      {"eq16", "Eq. 16", kEq16, &S::has_eq16, &S::eq16_fit, {&S::k}, {&S::k_stderr}},
      {"eq17", "Eq. 17", kEq17, &S::has_eq17, &S::eq17_fit, {&S::a, &S::b}, {&S::a_stderr, &S::b_stderr}},
      {"eq18", "Eq. 18", kEq18, &S::has_eq18, &S::eq18_fit, {&S::mu_s, &S::I0}, {&S::mu_s_stderr, &S::I0_stderr}},
      {"eq19", "Eq. 19", kEq19, &S::has_eq19, &S::eq19_fit, {&S::beta_inert, &S::beta_int, &S::m_int},
       {&S::beta_inert_stderr, &S::beta_int_stderr, &S::m_int_stderr}}};
  return laws;
}

// First-order propagation: for each present law, the Jacobian of every quantity with respect to its parameters
// by central differences (step 1e-6 max(|p|, stderr)), and sigma_q^2 = sum over the laws q uses of J C J^T with
// C the law's scaled covariance (its diagonal from the stderr values when the file has none: `diagonal_only`).
// The laws are fitted to different data (or the same points in different variables) separately, so their
// cross-covariances are taken as zero.
LawValues propagate(const ScalingLaws& L, double Re, double Ma, const LawValues& value,
                    std::vector<std::string>& diagonal_only) {
  LawValues var{};
  ScalingLaws M = L;  // perturbed one parameter at a time, then restored
  for (const LawParameters& law : law_parameters()) {
    if (!(L.*law.present)) continue;
    const std::size_t n = law.value.size();
    std::vector<double> C = (L.*law.info).covariance;
    if (C.size() != n * n) {
      C.assign(n * n, 0.0);
      for (std::size_t j = 0; j < n; ++j) C[j * n + j] = (L.*law.stderr_[j]) * (L.*law.stderr_[j]);
      if (L.has_eq19) diagonal_only.push_back(law.label);
    }
    std::vector<LawValues> J(n);  // J[j][q] = d quantity_q / d p_j
    for (std::size_t j = 0; j < n; ++j) {
      const double p0 = L.*law.value[j];
      const double scale = std::fmax(std::fabs(p0), L.*law.stderr_[j]);  // fmax ignores a NaN stderr
      const double h = 1e-6 * (scale > 0 && std::isfinite(scale) ? scale : 1.0);
      M.*law.value[j] = p0 + h;
      const LawValues up = evaluate_laws(M, Re, Ma);
      M.*law.value[j] = p0 - h;
      const LawValues down = evaluate_laws(M, Re, Ma);
      M.*law.value[j] = p0;
      const double step = (p0 + h) - (p0 - h);  // the step as represented
      for (int q = 0; q < kQuantities; ++q) J[j][q] = (up[q] - down[q]) / step;
    }
    for (int q = 0; q < kQuantities; ++q) {
      if (!(kUses[q] & law.bit) || !std::isfinite(value[q])) continue;
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = 0; j < n; ++j) var[q] += J[i][q] * C[i * n + j] * J[j][q];
    }
  }
  LawValues err;
  for (int q = 0; q < kQuantities; ++q) err[q] = std::isfinite(value[q]) ? std::sqrt(var[q]) : kNaN;
  return err;
}

}  // namespace

Prediction predict(const ScalingLaws& L, const PredictInput& in) {
  const double nan = kNaN;
  for (const auto& [name, v] : {std::pair<const char*, double>{"s", in.spacing}, {"shear rate", in.shear_rate},
                                 {"eta0", in.eta0}, {"B", in.B}, {"rho0", in.rho0}, {"the EOS exponent", in.eos_exponent}})
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(fmt::format("{} = {} is not a finite number > 0", name, v));
  Prediction p{};
  const double cs = std::sqrt(in.eos_exponent * in.B / in.rho0);
  p.Re = in.rho0 * in.shear_rate * in.spacing * in.spacing / in.eta0;
  p.Ma = in.shear_rate * in.spacing / cs;
  p.x19 = p.Ma / std::sqrt(p.Re);
  // A case that no SPH fluid of this kind can be: refused rather than answered with infinities.
  if (!std::isfinite(p.Re) || !std::isfinite(p.Ma) || !(p.Re > 0) || !(p.Ma > 0) || !std::isfinite(p.x19))
    throw std::invalid_argument(fmt::format("Re = {:.3g} and Ma = {:.3g} of these inputs are not finite numbers > 0",
                                            p.Re, p.Ma));
  if (p.Ma >= 1.0)
    throw std::invalid_argument(fmt::format(
        "Ma = shear rate * s / c_s = {:.3g} >= 1 (c_s = {:.3g} m/s): the shear is supersonic at the particle scale, "
        "where weakly compressible SPH, and the laws fitted to it, need Ma << 1 (the paper's cases have Ma <= 0.6); "
        "raise B or lower the shear rate or s",
        p.Ma, cs));
  const double x = p.x19;
  const LawValues v = evaluate_laws(L, p.Re, p.Ma);
  const LawValues e = propagate(L, p.Re, p.Ma, v, p.diagonal_only);
  p.P_norm = v[kPNorm];
  p.P_norm_stderr = e[kPNorm];
  p.P_tot = p.P_norm * in.eos_exponent * in.B;
  p.P_tot_stderr = p.P_norm_stderr * in.eos_exponent * in.B;
  p.I = v[kI];
  p.I_stderr = e[kI];
  p.density_error = v[kDensity];
  p.density_error_stderr = e[kDensity];
  p.pot_ratio = v[kPotRatio];
  p.pot_ratio_stderr = e[kPotRatio];
  p.eta_pot_over_eta0 = v[kEtaPot];
  p.eta_pot_stderr = e[kEtaPot];
  p.eta_kin_over_eta0 = v[kEtaKin];
  p.eta_kin_stderr = e[kEtaKin];
  p.below_threshold = std::isfinite(L.threshold) && p.P_norm < L.threshold;
  p.diss_deviation = nan;
  if (L.p_points.size() >= 2 && p.P_norm >= L.p_points.front() && p.P_norm <= L.p_points.back()) {
    const auto it = std::upper_bound(L.p_points.begin(), L.p_points.end(), p.P_norm);
    const std::size_t hi = std::min<std::size_t>(static_cast<std::size_t>(it - L.p_points.begin()), L.p_points.size() - 1);
    const std::size_t lo = hi - 1;
    const double t = std::log(p.P_norm / L.p_points[lo]) / std::log(L.p_points[hi] / L.p_points[lo]);
    const double d0 = L.diss_points[lo], d1 = L.diss_points[hi];
    if (d0 * d1 > 0)  // same sign: a power law between the two points (log-log), as the figures show them
      p.diss_deviation = (d0 > 0 ? 1.0 : -1.0) * std::exp(std::log(std::fabs(d0)) + t * std::log(d1 / d0));
    else
      p.diss_deviation = d0 + t * (d1 - d0);
  }
  // What cannot be predicted, grouped by the absent law it needs.
  auto absent = [&](const char* law, const LawFitInfo& info, const char* quantities) {
    p.unavailable.push_back(fmt::format("no fit of {}{}: cannot predict {}", law,
                                        info.note.empty() ? "" : " (" + info.note + ")", quantities));
  };
  if (!L.has_eq19)
    absent("Eq. 19", L.eq19_fit, "the total pressure, and with it the density error, the inertial number, the "
                                 "potential and kinetic viscosities and the dissipative-viscosity deviation");
  if (!L.has_eq16) absent("Eq. 16", L.eq16_fit, "the density error");
  if (!L.has_eq17) absent("Eq. 17", L.eq17_fit, "the kinetic viscosity");
  if (!L.has_eq18) absent("Eq. 18", L.eq18_fit, "the potential viscosity");
  // Laws that are used but weakly determined.
  auto weak = [&](const char* law, bool present, const LawFitInfo& f) {
    if (!present) return;
    if (f.dof <= 0)
      p.warnings.push_back(fmt::format("{} has as many parameters as points ({}; dof = {}): it interpolates them and "
                                       "its uncertainty is unknown",
                                       law, f.n_points, f.dof));
    else if (f.p_value < 1e-3)
      p.warnings.push_back(fmt::format("{} describes its points poorly (chi2/dof = {:.3g}/{}, p = {:.2g})", law, f.chi2,
                                       f.dof, f.p_value));
  };
  weak("Eq. 19", L.has_eq19, L.eq19_fit);
  weak("Eq. 16", L.has_eq16 && L.has_eq19, L.eq16_fit);
  weak("Eq. 17", L.has_eq17 && L.has_eq19, L.eq17_fit);
  weak("Eq. 18", L.has_eq18 && L.has_eq19, L.eq18_fit);
  if (x < L.x19_min || x > L.x19_max)
    p.warnings.push_back(fmt::format("Ma/Re^(1/2) = {:.3g} lies outside the fitted range {:.3g} .. {:.3g}: the laws "
                                     "are extrapolated",
                                     x, L.x19_min, L.x19_max));
  if (std::isfinite(p.P_norm) && std::isnan(p.diss_deviation))
    p.warnings.push_back(fmt::format("P_tot/Sigma_stiff = {:.3g} lies outside the measured points{}: no "
                                     "dissipative-viscosity deviation",
                                     p.P_norm,
                                     L.p_points.size() >= 2
                                         ? fmt::format(" ({:.3g} .. {:.3g})", L.p_points.front(), L.p_points.back())
                                         : std::string(" (fewer than 2 with P_tot > 0)")));
  // A law that is present but gives no finite value here describes nothing at this point.
  for (const auto& [name, v] : {std::pair<const char*, double>{"P_tot/Sigma_stiff", L.has_eq19 ? p.P_norm : 0.0},
                                 {"rho/rho0 - 1", L.has_eq16 && L.has_eq19 ? p.density_error : 0.0},
                                 {"eta_kin/eta0", L.has_eq17 && L.has_eq19 ? p.eta_kin_over_eta0 : 0.0},
                                 {"S_pot/P_tot", L.has_eq18 && L.has_eq19 ? p.pot_ratio : 0.0}})
    if (!std::isfinite(v) && (p.P_norm > 0 || std::string(name) == "P_tot/Sigma_stiff" || std::string(name) == "rho/rho0 - 1"))
      throw std::invalid_argument(fmt::format("the laws give {} = {} at Re = {:.3g}, Ma = {:.3g}: outside what they "
                                              "can describe",
                                              name, v, p.Re, p.Ma));
  if (!p.diagonal_only.empty())
    p.warnings.push_back(fmt::format("correlations unknown: diagonal errors only (no covariance stored for {}, as in "
                                     "files written before `sphshear analyze` stored it; the propagated errors "
                                     "neglect the correlations of the parameters)",
                                     joined(p.diagonal_only)));
  return p;
}

namespace {

std::string value(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("not predicted"); }
// A predicted value with its propagated standard error ("error unknown" when a law it uses has none, e.g. dof = 0).
std::string value_pm(double v, double e) {
  if (!std::isfinite(v)) return value(v);
  return std::isfinite(e) ? with_error(v, e) : fmt::format("{:.4g} (error unknown)", v);
}
std::string pm(double v, double e) { return with_error(v, e); }
std::string quality(const char* law, const LawFitInfo& f) {
  return fmt::format("    {}: {} points, chi2/dof = {:.3g}/{}, p = {:.3g}\n", law, f.n_points, f.chi2, f.dof, f.p_value);
}

}  // namespace

std::string format_prediction(const Prediction& p, const PredictInput& in, const ScalingLaws& L) {
  std::ostringstream out;
  out << fmt::format("sphshear prediction for s = {:g} m, shear rate = {:g} 1/s, eta0 = {:g} Pa s, B = {:g} Pa\n",
                     in.spacing, in.shear_rate, in.eta0, in.B);
  if (L.origin == reference_laws_origin)
    out << fmt::format("  reference laws: {}\n  (the {}; --fits FILE uses other laws)\n", L.source, L.origin);
  else
    out << fmt::format("  fits: {}\n  source: {}\n", L.origin, L.source);
  out << fmt::format("  Re = {:.4g}, Ma = {:.4g}, Ma/Re^(1/2) = {:.4g}\n", p.Re, p.Ma, p.x19);
  const std::string eq19 = L.has_eq19 ? fmt::format("Eq. 19: beta_inert = {}, beta_int = {}, m_int = {}",
                                                    pm(L.beta_inert, L.beta_inert_stderr),
                                                    pm(L.beta_int, L.beta_int_stderr), pm(L.m_int, L.m_int_stderr))
                                      : std::string("Eq. 19 absent");
  out << fmt::format("  total pressure          P_tot/Sigma_stiff = {}  ({}{})\n", value_pm(p.P_norm, p.P_norm_stderr),
                     std::isfinite(p.P_tot) ? fmt::format("P_tot = {} Pa; ", value_pm(p.P_tot, p.P_tot_stderr))
                                            : std::string(),
                     eq19);
  out << fmt::format("  density error           rho/rho0 - 1      = {}  ({})\n",
                     value_pm(p.density_error, p.density_error_stderr),
                     L.has_eq16 ? "Eq. 16: k = " + pm(L.k, L.k_stderr) : std::string("Eq. 16 absent"));
  out << fmt::format("  inertial number         I                 = {}\n", value_pm(p.I, p.I_stderr));
  out << fmt::format("  potential viscosity     eta_pot/eta0      = {}  (S_pot/P_tot = {}; {})\n",
                     value_pm(p.eta_pot_over_eta0, p.eta_pot_stderr), value_pm(p.pot_ratio, p.pot_ratio_stderr),
                     L.has_eq18 ? fmt::format("Eq. 18: mu_s = {}, I0 = {}", pm(L.mu_s, L.mu_s_stderr), pm(L.I0, L.I0_stderr))
                                : std::string("Eq. 18 absent"));
  out << fmt::format("  kinetic viscosity       |eta_kin|/eta0    = {}  ({})\n",
                     value_pm(p.eta_kin_over_eta0, p.eta_kin_stderr),
                     L.has_eq17 ? fmt::format("Eq. 17: a = {}, b = {}", pm(L.a, L.a_stderr), pm(L.b, L.b_stderr))
                                : std::string("Eq. 17 absent"));
  std::string threshold;
  if (std::isfinite(L.threshold) && std::isfinite(p.P_norm))
    threshold = fmt::format("{} the 0.5 % threshold P_tot/Sigma_stiff = {:.3g} (bracket {:.3g} .. {:.3g})",
                            p.below_threshold ? "below" : "above", L.threshold, L.threshold_lower, L.threshold_upper);
  else if (std::isfinite(L.threshold))
    threshold = fmt::format("0.5 % threshold P_tot/Sigma_stiff = {:.3g}", L.threshold);
  else
    threshold = fmt::format("threshold not bracketed: {}, {:.3g} .. {:.3g}", L.threshold_status, L.threshold_lower,
                            L.threshold_upper);
  out << fmt::format("  dissipative viscosity   eta_diss/eta0 - 1 = {}  ({}interpolated between {} measured points; {})\n",
                     value(p.diss_deviation), std::isfinite(p.diss_deviation) ? "no error estimate: " : "",
                     L.p_points.size(), threshold);
  out << "  errors (±): first-order propagation of the covariances of the laws' parameters\n";
  out << "  fits used (standard errors scaled by sqrt(chi2/dof), docs/analysis.md):\n";
  if (L.has_eq16) out << quality("Eq. 16", L.eq16_fit);
  if (L.has_eq17) out << quality("Eq. 17", L.eq17_fit);
  if (L.has_eq18) out << quality("Eq. 18", L.eq18_fit);
  if (L.has_eq19) out << quality("Eq. 19", L.eq19_fit);
  for (const std::string& u : p.unavailable) out << "  not predicted: " << u << "\n";
  for (const std::string& w : p.warnings) out << "  warning: " << w << "\n";
  return out.str();
}

Json prediction_json(const Prediction& p, const PredictInput& in, const ScalingLaws& laws) {
  Json j = Json::object();
  j.set("schema", "sphshear-prediction/1");
  j.set("input", Json::object()
                     .set("spacing", with_unit(in.spacing, "m"))
                     .set("shear_rate", with_unit(in.shear_rate, "1/s"))
                     .set("eta0", with_unit(in.eta0, "Pa s"))
                     .set("B", with_unit(in.B, "Pa"))
                     .set("rho0", with_unit(in.rho0, "kg/m^3")));
  j.set("laws_source", laws.source);
  j.set("dimensionless", Json::object().set("Re", p.Re).set("Ma", p.Ma).set("Ma_over_sqrt_Re", p.x19));
  // null where not predicted (the reasons are in "unavailable").
  j.set("predicted", Json::object()
                         .set("P_tot_over_Sigma_stiff", quantity(p.P_norm, p.P_norm_stderr, "1"))
                         .set("P_tot", quantity(p.P_tot, p.P_tot_stderr, "Pa"))
                         .set("density_error", quantity(p.density_error, p.density_error_stderr, "1"))
                         .set("I", quantity(p.I, p.I_stderr, "1"))
                         .set("S_pot_over_P_tot", quantity(p.pot_ratio, p.pot_ratio_stderr, "1"))
                         .set("eta_pot_over_eta0", quantity(p.eta_pot_over_eta0, p.eta_pot_stderr, "1"))
                         .set("eta_kin_over_eta0", quantity(p.eta_kin_over_eta0, p.eta_kin_stderr, "1"))
                         .set("S_diss_over_Sigma_shear_minus_1", quantity(p.diss_deviation, kNaN, "1")));
  j.set("below_threshold", p.below_threshold);
  j.set("unavailable", Json::array_of(p.unavailable));
  j.set("warnings", Json::array_of(p.warnings));
  return j;
}

}  // namespace sph

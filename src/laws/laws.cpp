#include "laws/laws.hpp"

#include <stdexcept>

namespace sph::laws {

const std::vector<LawInfo>& all() {
  static const std::vector<LawInfo> laws{
      {Law::eq16, "eq16", "Eq. 16", "P_tot/Sigma_stiff = k (rho/rho0 - 1)", "", "k = 1", {"k"}, {}},
      {Law::eq17, "eq17", "Eq. 17", "|S_kin|/Sigma_shear = a (Re/I)^b", "", "b ~ 2", {"a", "b"}, {}},
      {Law::eq18, "eq18", "Eq. 18", "S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1)", "J = P_tot/Sigma_stiff",
       "constant below J ~ 1e-3, rising above", {"mu_s", "I0"}, {}},
      {Law::eq19, "eq19", "Eq. 19", "P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1",
       "x = Ma/Re^(1/2)", "m_int ~ 2/3, x_c ~ 3e-3", {"beta_inert", "beta_int", "m_int"}, {{"x_c", "crossover"}}},
  };
  return laws;
}

const LawInfo& info(Law law) { return all()[static_cast<std::size_t>(law)]; }

const LawInfo& info(const std::string& key) {
  for (const LawInfo& law : all())
    if (law.key == key) return law;
  throw std::invalid_argument("'" + key + "' is not a scaling law (eq16, eq17, eq18, eq19)");
}

std::string statement(const LawInfo& law) { return law.where.empty() ? law.formula : law.formula + ", " + law.where; }

std::vector<std::string> parameter_names(const LawInfo& law) {
  std::vector<std::string> names = law.parameters;
  for (const DerivedParameter& d : law.derived) names.push_back(d.name);
  return names;
}

}  // namespace sph::laws

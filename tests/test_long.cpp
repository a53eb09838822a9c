// Longer physics checks (ctest label "long", run with `ctest --preset long`): a full default-size run from
// a disordered packed state, the situation of the paper's simulations.
#include <cmath>

#include <gtest/gtest.h>

#include "config.hpp"
#include "run.hpp"

namespace {

TEST(LongPhysics, PackedDefaultCaseToStrain50) {
  sph::Config c = sph::default_config();
  c.packing.perturbation = 0.2;
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.write_file = false;
  const sph::RunSummary r = sph::run_case_default(c, options);
  const sph::Derived& d = r.derived;
  // The packed state is disordered, at rest with a negative pressure.
  EXPECT_GT(r.packing.steps, 100);
  EXPECT_LT(r.packing.resting_pressure, 0.0);
  // Eq. 16: the EOS pressure follows the density deviation, P ~ Sigma_stiff (rho/rho0 - 1) (to first order in
  // rho/rho0 - 1, here of order 1e-3).
  const double x = r.results.density_mean.value / c.fluid.rho0 - 1.0;
  EXPECT_NEAR(r.results.pressure_eos_mean.value / (d.Sigma_stiff * x), 1.0, 0.02);
  // At this low pressure the dissipative part carries the shear stress: S_diss/Sigma_shear near 1 (within
  // 10 %: xi = 23.9 is the paper's calibration for its packing), the kinetic part is small and positive.
  EXPECT_NEAR(r.results.S_diss.value / d.Sigma_shear, 1.0, 0.1);
  EXPECT_GT(r.results.S_kin.value, 0.0);
  EXPECT_LT(r.results.S_kin.value, 0.01 * d.Sigma_shear);
  EXPECT_LT(std::fabs(r.results.S_pot.value), 0.2 * d.Sigma_shear);
  RecordProperty("S_diss_over_Sigma_shear", std::to_string(r.results.S_diss.value / d.Sigma_shear));
  RecordProperty("S_kin_over_Sigma_shear", std::to_string(r.results.S_kin.value / d.Sigma_shear));
  RecordProperty("S_pot_over_Sigma_shear", std::to_string(r.results.S_pot.value / d.Sigma_shear));
  RecordProperty("P_tot_over_Sigma_stiff", std::to_string(r.results.P_tot.value / d.Sigma_stiff));
}

}  // namespace

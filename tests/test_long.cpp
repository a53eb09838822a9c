// Longer physics checks (ctest label "long", run with `ctest --preset long`): a full default-size run from
// a disordered packed state, the situation of the paper's simulations.
#include <cmath>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "engine/run.hpp"

namespace {

TEST(LongPhysics, PackedDefaultCaseToStrain50) {
  sph::Config c = sph::default_config();
  c.packing.start = "lattice";
  c.packing.perturbation = 0.2;
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.write_file = false;
  const sph::RunSummary r = sph::run_case_default(c, options);
  const sph::Derived& d = r.derived;
  // The packed state is disordered, at rest with a negative pressure.
  EXPECT_GT(r.packing.steps, 100);
  EXPECT_LT(r.packing.resting_pressure, 0.0);
  // Eq. 16: the total pressure follows the density deviation, P_tot ~ Sigma_stiff (rho/rho0 - 1). Measured
  // here: rho/rho0 - 1 = 0.0261, P_tot/Sigma_stiff = 0.0268 (ratio 1.03). The mean EOS pressure lies above
  // (ratio 1.22): (rho/rho0)^7 is convex, and the densities of the disordered state fluctuate.
  const double x = r.results.density_mean.value / c.fluid.rho0 - 1.0;
  EXPECT_GT(x, 0.0);
  EXPECT_NEAR(r.results.P_tot.value / (d.Sigma_stiff * x), 1.0, 0.1);
  EXPECT_GT(r.results.pressure_eos_mean.value, r.results.P_tot.value);
  // The dissipative part carries the shear stress: S_diss/Sigma_shear near 1 (measured 0.939 at
  // P_tot/Sigma_stiff = 0.027, where the paper too sees the dissipative viscosity deviate by several per
  // cent), the kinetic part is small and positive (measured 1.0e-4), the potential part a few per cent
  // (measured 0.048).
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

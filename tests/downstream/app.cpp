// A program outside sphshear, built against its install (find_package(sphshear), sphshear::core), that runs
// a small case through the library and checks it:
//   1. a Simulation of the default cell (N = 1000) from a perturbed lattice under shear: the step count, the
//      particle count, finite stresses and a peculiar momentum that stays at round-off;
//   2. run_case_default of a short case (perturbed lattice, packing, strain 2) twice: the configured step
//      count, N, finite results, and the same bits both times;
//   3. the installed `sphshear run` on the same case, written as TOML: the same results table (every line up
//      to the timings).
// Usage: app SPHSHEAR_EXECUTABLE WORK_DIR [--kokkos-threads=N]. Exit status 0 when every check passes.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>

#include "engine/build_space.hpp"
#include "io/config.hpp"
#include "app/kokkos_args.hpp"
#include "engine/run.hpp"
#include "engine/simulation.hpp"
#include "sphshear_config.hpp"
#include "sphshear_git.hpp"

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
  std::cout << (ok ? "  ok    " : "  FAIL  ") << what << "\n";
  if (!ok) ++failures;
}

bool finite(const sph::Estimate& e) { return std::isfinite(e.value) && std::isfinite(e.stderr_); }

bool same_bits(const sph::Estimate& a, const sph::Estimate& b) {
  return std::memcmp(&a.value, &b.value, sizeof(double)) == 0 &&
         std::memcmp(&a.stderr_, &b.stderr_, sizeof(double)) == 0;
}

// The results table without the lines that differ between two runs of one case (wall time, run file).
std::string table_without_timings(const std::string& table) {
  std::istringstream in(table);
  std::string line, out;
  while (std::getline(in, line)) {
    if (line.rfind("  time loop:", 0) == 0 || line.rfind("  run file:", 0) == 0 ||
        line.rfind("  checkpoints:", 0) == 0)
      continue;
    out += line + "\n";
  }
  return out;
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

int main(int argc, char* argv[]) {
  if (argc < 3) {
    std::cerr << "usage: app SPHSHEAR_EXECUTABLE WORK_DIR [--kokkos-threads=N]\n";
    return 2;
  }
  const std::string executable = argv[1];
  const std::filesystem::path work = argv[2];
  std::filesystem::create_directories(work);
  std::string threads_arg = "--kokkos-threads=1";
  for (int k = 3; k < argc; ++k)
    if (std::strncmp(argv[k], "--kokkos-", 9) == 0 && std::strstr(argv[k], "threads=") != nullptr) threads_arg = argv[k];

  std::vector<char*> kokkos_argv = {argv[0], threads_arg.data()};
  sph::KokkosArguments kokkos_args(static_cast<int>(kokkos_argv.size()), kokkos_argv.data());
  Kokkos::ScopeGuard kokkos(kokkos_args.argc(), kokkos_args.argv());

  std::cout << "sphshear " << SPHSHEAR_VERSION_STRING << " (" << SPHSHEAR_BACKEND_NAME << ", commit "
            << SPHSHEAR_GIT_COMMIT << ") on " << sph::default_execution_space_description() << "\n";
  check(std::strlen(SPHSHEAR_GIT_COMMIT) > 0, std::string("SPHSHEAR_GIT_COMMIT = ") + SPHSHEAR_GIT_COMMIT);

  // ---- 1. Simulation: 200 steps of the default cell from a perturbed lattice -------------------------
  {
    sph::Config c = sph::default_config();
    sph::validate(c);
    sph::Simulation<sph::BuildExecutionSpace> sim(c);
    sim.perturb(0.2, 3);
    sim.set_streaming_velocity();
    sim.prepare();
    const std::int64_t steps = 200;
    for (std::int64_t k = 0; k < steps; ++k) sim.step();
    const sph::StateSums s = sim.sums();
    const sph::Derived& d = sim.derived();
    check(sim.n_particles() == 1000 && d.n_particles == 1000,
          "Simulation: N = " + std::to_string(sim.n_particles()) + " (expected 1000)");
    check(sim.step_count() == steps, "Simulation: " + std::to_string(sim.step_count()) + " steps taken of " +
                                         std::to_string(steps));
    bool stress_finite = std::isfinite(s.density) && std::isfinite(s.pressure);
    for (int k = 0; k < 9; ++k)
      stress_finite = stress_finite && std::isfinite(s.kinetic.t[k]) && std::isfinite(s.potential.t[k]) &&
                      std::isfinite(s.dissipative.t[k]);
    check(stress_finite, "Simulation: stress sums, density and pressure finite");
    // The start has no peculiar velocity and the pair forces are antisymmetric: the peculiar momentum stays
    // at round-off of the streaming momentum scale m N shear_rate L.
    const double scale = d.mass * d.n_particles * c.shear.shear_rate * d.L;
    double p = 0.0;
    for (int a = 0; a < 3; ++a) p = std::max(p, std::fabs(s.momentum_peculiar[a]));
    std::ostringstream what;
    what << "Simulation: |peculiar momentum| = " << p << " <= 1e-10 m N shear_rate L = " << 1e-10 * scale;
    check(std::isfinite(p) && p <= 1e-10 * scale, what.str());
    const double rho = s.density / d.n_particles / c.fluid.rho0;
    check(std::isfinite(rho) && std::fabs(rho - 1.0) < 0.05, "Simulation: <rho>/rho0 = " + std::to_string(rho) +
                                                                 " within 5 % of 1");
  }

  // ---- 2. run_case_default twice on a short case --------------------------------------------------
  sph::Config c = sph::default_config();
  c.packing.start = "lattice";
  c.packing.perturbation = 0.1;
  c.packing.seed = 7;
  c.packing.tolerance = 1e-6;  // a short packing: this checks the library, not the state
  c.shear.total_strain = 2.0;
  c.output.file = (work / "binary-run.h5").string();
  sph::validate(c);
  const sph::Derived d = sph::derive(c);
  sph::RunOptions options;
  options.progress = sph::ProgressMode::None;
  options.write_file = false;
  const sph::RunSummary r1 = sph::run_case_default(c, options);
  const sph::RunSummary r2 = sph::run_case_default(c, options);
  // dt = 0.25 h / c_s = 5e-6 s for the default fluid: strain 2 at 1000 1/s is 400 steps.
  check(std::fabs(d.dt / 5e-6 - 1.0) < 1e-12 && d.n_steps == 400 && r1.steps == d.n_steps,
        "run_case: " + std::to_string(r1.steps) + " steps taken, configured " + std::to_string(d.n_steps) +
            " (strain 2 / (shear_rate dt) = 400)");
  check(r1.derived.n_particles == 1000, "run_case: N = " + std::to_string(r1.derived.n_particles));
  check(r1.packing.steps > 0, "run_case: packing took " + std::to_string(r1.packing.steps) + " steps");
  const sph::Results& a = r1.results;
  const sph::Results& b = r2.results;
  check(finite(a.S_kin) && finite(a.S_pot) && finite(a.S_diss) && finite(a.S_tot) && finite(a.P_tot) &&
            finite(a.density_mean),
        "run_case: S_kin, S_pot, S_diss, S_tot, P_tot, <rho> finite");
  check(a.S_diss.value > 0.0, "run_case: S_diss = " + std::to_string(a.S_diss.value) + " Pa > 0");
  check(r2.steps == r1.steps && r2.packing.steps == r1.packing.steps && same_bits(a.S_kin, b.S_kin) &&
            same_bits(a.S_pot, b.S_pot) && same_bits(a.S_diss, b.S_diss) && same_bits(a.S_tot, b.S_tot) &&
            same_bits(a.P_tot, b.P_tot) && same_bits(a.density_mean, b.density_mean) &&
            a.n_samples_averaged == b.n_samples_averaged,
        "run_case: a second run gives the same bits");

  // ---- 3. The installed executable on the same case ---------------------------------------------------
  const auto toml = work / "case.toml";
  std::ofstream(toml) << sph::to_toml(c);
  const auto out_file = work / "binary-run.out";
  const std::string command = "\"" + executable + "\" run \"" + toml.string() + "\" --overwrite --progress none " +
                              threads_arg + " > \"" + out_file.string() + "\"";
  std::cout << "  running: " << command << "\n";
  const int status = std::system(command.c_str());
  check(status == 0, "sphshear run: exit status " + std::to_string(status));
  const std::string expected = table_without_timings(sph::format_results_table(r1));
  const std::string got = table_without_timings(read_file(out_file));
  check(!expected.empty() && got == expected, "sphshear run: the same results table as run_case");
  if (got != expected) std::cout << "--- run_case:\n" << expected << "--- sphshear run:\n" << got;
  std::cout << table_without_timings(sph::format_results_table(r1));

  if (failures > 0) {
    std::cout << failures << " check(s) failed\n";
    return 1;
  }
  std::cout << "all checks passed\n";
  return 0;
}

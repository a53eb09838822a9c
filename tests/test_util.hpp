// Helpers shared by the tests: scratch files and directories, the message of an expected exception, an
// environment variable set for the lifetime of an object, array norms, the sheared members and prepared
// starts of the engine tests, and the small sweep of the sweep tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "engine/simulation.hpp"
#include "io/config.hpp"

namespace sph::test {

// An environment variable set (or, for a null value, unset) for the lifetime of the object and restored after,
// for tests of the environment switches (SPHSHEAR_PAIR_GEOMETRY, SPHSHEAR_ROW_BLOCKS, the sweep's children).
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) old_ = old;
    if (value != nullptr)
      ::setenv(name, value, 1);
    else
      ::unsetenv(name);
  }
  ~ScopedEnv() {
    if (had_)
      ::setenv(name_.c_str(), old_.c_str(), 1);
    else
      ::unsetenv(name_.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::string name_, old_;
  bool had_ = false;
};

// ---- Scratch files ----

// The directory `name` of the tests' group `group` below the temporary directory, made empty.
inline std::filesystem::path fresh_dir(const std::string& group, const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "sphshear-tests" / group / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// A path `name` in the tests' directory (of `group`, if not empty) with no file there, nor a checkpoint of
// one (a run refuses an existing output without --overwrite, and a fresh start must find no checkpoint).
inline std::string temp_file(const std::string& name, const std::string& group = "") {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "sphshear-tests" / group;
  std::filesystem::create_directories(dir);
  for (const char* suffix : {"", ".checkpoint", ".checkpoint.prev", ".checkpoint.new"})
    std::filesystem::remove(dir / (name + suffix));
  return (dir / name).string();
}

// The run files below `dir` (every .h5 file but a sweep's sweep.h5), sorted.
inline std::vector<std::filesystem::path> run_files(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> out;
  if (!std::filesystem::exists(dir)) return out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.path().extension() == ".h5" && e.path().filename() != "sweep.h5") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// The file names of `paths`, in their order.
inline std::vector<std::string> file_names(const std::vector<std::filesystem::path>& paths) {
  std::vector<std::string> out;
  for (const std::filesystem::path& p : paths) out.push_back(p.filename().string());
  return out;
}

// ---- Expected errors ----

// The message of the exception of type E that `f` throws; fails the test if it throws nothing or another type.
template <class E, class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected another exception type, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "nothing was thrown";
  return {};
}

// ---- Numbers ----

// The largest |a_i| (0 for an empty array).
inline double max_abs(const std::vector<double>& a) {
  double m = 0.0;
  for (double x : a) m = std::max(m, std::fabs(x));
  return m;
}

// The largest |a_i - b_i| (a and b of the same size).
inline double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::fabs(a[i] - b[i]));
  return m;
}

// ---- Engine cases ----

// `count` (at most 3) members under strong shear that differ in every per-member parameter (B, eta0, shear
// rate, hence dt and offset), their lists rebuilt and filtered every few steps, with run.pair_list
// `pair_list` and run.reorder `reorder` ("never": the particles keep their order in memory).
inline std::vector<sph::Config> sheared_members(int count, const std::string& pair_list,
                                                const std::string& reorder = "never") {
  std::vector<sph::Config> out;
  const double B[3] = {1.0e3, 400.0, 4.0e4}, eta0[3] = {1.0, 0.1, 0.01}, rate[3] = {5000.0, 2000.0, 300.0};
  for (int k = 0; k < count; ++k) {
    sph::Config c = sph::default_config();
    c.fluid.B = B[k];
    c.fluid.eta0 = eta0[k];
    c.shear.shear_rate = rate[k];
    c.run.pair_list = pair_list;
    c.run.reorder = reorder;
    out.push_back(c);
  }
  return out;
}

// Every member of `engine` (an Ensemble) on its lattice perturbed by 0.2 s with seed `seed` + k, with the
// streaming velocity, then prepared.
template <class Engine>
void start_perturbed(Engine& engine, unsigned seed) {
  for (int k = 0; k < engine.size(); ++k) {
    sph::Simulation<Kokkos::Serial> sim(engine.config(k));
    sim.perturb(0.2, seed + static_cast<unsigned>(k));
    sim.set_streaming_velocity();
    engine.set_state(k, sim.positions(), sim.velocities());
  }
  engine.prepare();
}

// ---- Sweeps ----

// Six kept combinations in five classes; (1e-4, 1000, 0.1, 4e4) and (1e-3, 10, 0.1, 400) share Re = 0.1,
// Ma = 0.005976. Strain 0.05 (10, 34 and 335 steps); the tier cap leaves out the two slow classes
// (Re = 0.001, 1000 steps): the tier runs three classes, one with a similarity check (a run of one seed more).
// The shortest class has 10 steps (2 samples in its window): allowed here, where the mechanics are tested.
// `output_keys` go into [base.output].
inline std::string small_sweep(const std::string& dir, int seeds = 1, const std::string& output_keys = "") {
  return "[sweep]\nname='small'\noutput_dir='" + dir + "'\nsimilarity_checks=1\nseeds=" + std::to_string(seeds) +
         "\ndefault_tier='test'\n"
         "[grid]\nspacing=[1e-4, 1e-3]\nshear_rate=[10.0, 1000.0]\neta0=[0.1]\nB=[400.0, 4e4]\n"
         "[tiers]\ntest=400\n"
         "[base.shear]\ntotal_strain=0.05\n[base.packing]\nstart='lattice'\nperturbation=0.2\n[base.output]\n"
         "sample_every=2\n" + output_keys + "[base.run]\nmin_window_samples=2\n";
}

}  // namespace sph::test

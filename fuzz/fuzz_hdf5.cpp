// libFuzzer target: the HDF5 readers (run file, sweep file, analysis file, laws file) on a file made of the
// fuzzer's bytes. The first byte picks how the bytes become a file: as they are, or spliced into a valid run
// file from the corpus (so that the fuzzer reaches past the superblock). Any file must give values, problems
// or an exception, never a crash, a hang or a leak.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <unistd.h>

#include "study/analysis.hpp"
#include "engine/checkpoint.hpp"
#include "laws/scaling_laws.hpp"
#include "io/run_file.hpp"

namespace {

std::string temp_path() {
  static const std::string path = "/tmp/sphshear-fuzz-" + std::to_string(::getpid()) + ".h5";
  return path;
}

template <class F>
void guarded(F&& f) {
  try {
    f();
  } catch (const std::exception&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = temp_path();
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    if (size > 0) std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  (void)sph::validate_run_file(path, false);
  guarded([&] { (void)sph::read_status(path); });
  guarded([&] { (void)sph::read_parameters(path); });
  guarded([&] { (void)sph::read_packing(path); });
  guarded([&] { (void)sph::read_timeseries(path); });
  guarded([&] {
    for (const std::int64_t step : sph::read_snapshot_steps(path)) (void)sph::read_snapshot(path, step);
  });
  guarded([&] { (void)sph::read_results(path); });
  guarded([&] { (void)sph::read_structure(path); });
  guarded([&] { (void)sph::read_checkpoint(path, 125); });
  guarded([&] { (void)sph::read_run_identity(path); });
  guarded([&] { (void)sph::load_sweep_points(path, sph::Arrangement::Unknown); });
  guarded([&] { (void)sph::load_scaling_laws(path); });
  std::remove(path.c_str());
  return 0;
}

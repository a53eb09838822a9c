// libFuzzer target: the TOML loaders of a run input (parse_config, apply_overrides, validate) and of a sweep
// (parse_sweep_spec). Any input must give a value or a ConfigError, never a crash, a hang or a leak.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <cstdio>

#include <unistd.h>

#include "io/config.hpp"
#include "laws/scaling_laws.hpp"
#include "study/sweep.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    sph::Config c = sph::parse_config(text, "fuzz.toml");
    sph::validate(c);
    (void)sph::derive(c);
    (void)sph::to_toml(c);
  } catch (const sph::ConfigError&) {
  }
  // The same bytes as one --set override (section.key=value).
  try {
    sph::Config c = sph::default_config();
    sph::apply_overrides(c, {text});
  } catch (const sph::ConfigError&) {
  }
  try {
    (void)sph::parse_sweep_spec(text, "fuzz-sweep.toml", "/nonexistent-fuzz-dir");
  } catch (const sph::ConfigError&) {
  }
  // The same bytes as a laws file of `sphshear analyze` (the input of `sphshear predict --fits`).
  static const std::string laws = "/tmp/sphshear-fuzz-" + std::to_string(::getpid()) + ".laws.toml";
  if (std::FILE* f = std::fopen(laws.c_str(), "wb")) {
    if (size > 0) std::fwrite(data, 1, size, f);
    std::fclose(f);
    try {
      (void)sph::load_scaling_laws(laws);
    } catch (const std::exception&) {
    }
    std::remove(laws.c_str());
  }
  return 0;
}

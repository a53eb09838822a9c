// Tests of the input module (src/io/config.hpp): parsing, validation, overrides, TOML round trip, derived values.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include <gtest/gtest.h>

#include "io/config.hpp"
#include "test_util.hpp"

namespace {

using sph::Config;
using sph::ConfigError;

// The message of the ConfigError that `f` throws.
template <class F>
std::string config_error(F&& f) {
  return sph::test::error_of<ConfigError>(f);
}

#define EXPECT_CONTAINS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) \
    << "'" << (text) << "' does not contain '" << (part) << "'"

// Exact, field by field (doubles compared bit-exactly via ==).
void expect_same(const Config& a, const Config& b) {
  EXPECT_EQ(a.particles.n_per_side, b.particles.n_per_side);
  EXPECT_EQ(a.particles.spacing, b.particles.spacing);
  EXPECT_EQ(a.particles.h_over_s, b.particles.h_over_s);
  EXPECT_EQ(a.fluid.rho0, b.fluid.rho0);
  EXPECT_EQ(a.fluid.eos_exponent, b.fluid.eos_exponent);
  EXPECT_EQ(a.fluid.B, b.fluid.B);
  EXPECT_EQ(a.fluid.eta0, b.fluid.eta0);
  EXPECT_EQ(a.fluid.xi, b.fluid.xi);
  EXPECT_EQ(a.fluid.epsilon, b.fluid.epsilon);
  EXPECT_EQ(a.shear.shear_rate, b.shear.shear_rate);
  EXPECT_EQ(a.shear.total_strain, b.shear.total_strain);
  EXPECT_EQ(a.packing.perturbation, b.packing.perturbation);
  EXPECT_EQ(a.packing.seed, b.packing.seed);
  EXPECT_EQ(a.packing.tolerance, b.packing.tolerance);
  EXPECT_EQ(a.packing.max_steps, b.packing.max_steps);
  EXPECT_EQ(a.output.file, b.output.file);
  EXPECT_EQ(a.output.sample_every, b.output.sample_every);
  EXPECT_EQ(a.output.snapshot_every, b.output.snapshot_every);
  EXPECT_EQ(a.run.step_limit, b.run.step_limit);
  EXPECT_EQ(a.run.allow_long, b.run.allow_long);
}

Config with_overrides(const std::vector<std::string>& overrides) {
  Config c;
  sph::apply_overrides(c, overrides);
  return c;
}

// ---- Defaults and derived quantities ------------------------------------------------------------------

TEST(ConfigDefault, EmbeddedDefaultEqualsStructDefaults) {
  const Config c = sph::default_config();
  expect_same(c, Config{});
  EXPECT_EQ(c.particles.n_per_side, 10);
  EXPECT_EQ(c.particles.spacing, 1.0e-4);
  EXPECT_EQ(c.fluid.B, 400.0);
  EXPECT_EQ(c.output.file, "run.h5");
  EXPECT_FALSE(c.run.allow_long);
}

TEST(ConfigDefault, DefaultFileOnDiskEqualsEmbeddedDefault) {
  expect_same(sph::load_config_file(SPHSHEAR_SOURCE_DIR "/inputs/default.toml"), sph::default_config());
}

TEST(ConfigDefault, EmptyInputKeepsDefaults) { expect_same(sph::parse_config(""), Config{}); }

TEST(ConfigDerive, DefaultCase) {
  const sph::Derived d = sph::derive(sph::default_config());
  EXPECT_EQ(d.n_steps, 10000);
  EXPECT_NEAR(d.Re, 0.1, 1e-12 * 0.1);
  EXPECT_NEAR(d.Ma, 0.1 / std::sqrt(2.8), 1e-12 * 0.1 / std::sqrt(2.8));
  EXPECT_NEAR(d.dt, 5e-6, 1e-12 * 5e-6);
  EXPECT_NEAR(d.sound_speed, std::sqrt(2.8), 1e-12 * std::sqrt(2.8));
  EXPECT_EQ(d.s, 1e-4);
  EXPECT_EQ(d.h, 1e-4);
  EXPECT_NEAR(d.L, 1e-3, 1e-12 * 1e-3);
  EXPECT_NEAR(d.volume, 1e-9, 1e-12 * 1e-9);
  EXPECT_EQ(d.n_particles, 1000);
  EXPECT_NEAR(d.mass, 1e-9, 1e-12 * 1e-9);
  EXPECT_NEAR(d.Re_system, 10.0, 1e-12 * 10.0);
  EXPECT_NEAR(d.Sigma_inert, 10.0, 1e-12 * 10.0);
  EXPECT_NEAR(d.Sigma_shear, 100.0, 1e-12 * 100.0);
  EXPECT_NEAR(d.Sigma_stiff, 2800.0, 1e-12 * 2800.0);
}

TEST(ConfigDerive, AcousticLimitAndNonIntegralStepCount) {
  // eta0 = 1e-3: the viscous limit 0.05 h^2 rho0/eta0 = 5e-4 s exceeds the acoustic one 0.25 h/c_s.
  Config c = with_overrides({"fluid.eta0=1e-3", "shear.total_strain=1"});
  const sph::Derived d = sph::derive(c);
  const double dt_acoustic = 0.25 * 1e-4 / std::sqrt(2.8);
  EXPECT_NEAR(d.dt, dt_acoustic, 1e-12 * dt_acoustic);
  // 1 / (1000 * 1.494e-5) = 66.93 -> 67 steps.
  EXPECT_EQ(d.n_steps, 67);
  EXPECT_NEAR(d.Re, 10.0, 1e-12 * 10.0);
}

TEST(ConfigDerive, StepCountRoundsUpWhenClearlyAboveAnInteger) {
  // strain 50.0001 at gammadot dt = 5e-3 is 10000.02 steps: 10001, not 10000.
  const sph::Derived d = sph::derive(with_overrides({"shear.total_strain=50.0001"}));
  EXPECT_EQ(d.n_steps, 10001);
}

TEST(ConfigDerive, ZeroShearRateAndZeroViscosity) {
  const sph::Derived d = sph::derive(with_overrides({"shear.shear_rate=0", "fluid.eta0=0"}));
  EXPECT_EQ(d.n_steps, 0);
  EXPECT_NEAR(d.dt, 0.25 * 1e-4 / std::sqrt(2.8), 1e-12 * 1.5e-5);
  EXPECT_TRUE(std::isinf(d.Re));
  EXPECT_TRUE(std::isinf(d.Re_system));
  EXPECT_EQ(d.Ma, 0.0);
  EXPECT_EQ(d.Sigma_shear, 0.0);
}

// ---- Parsing -----------------------------------------------------------------------------------------

TEST(ConfigParse, PartialInputKeepsOtherDefaults) {
  const Config c = sph::parse_config("[fluid]\neta0 = 0.2\n[output]\nfile = \"a.h5\"\n");
  EXPECT_EQ(c.fluid.eta0, 0.2);
  EXPECT_EQ(c.output.file, "a.h5");
  Config expected;
  expected.fluid.eta0 = 0.2;
  expected.output.file = "a.h5";
  expect_same(c, expected);
}

TEST(ConfigParse, UnknownKeyRejectedWithFullNameAndAllowedKeys) {
  const std::string msg = config_error([] { sph::parse_config("[fluid]\netta0 = 0.1\n", "case.toml"); });
  EXPECT_CONTAINS(msg, "unknown key 'fluid.etta0'");
  EXPECT_CONTAINS(msg, "rho0, eos_exponent, B, eta0, xi, epsilon");
  EXPECT_CONTAINS(msg, "case.toml:2");
}

TEST(ConfigParse, UnknownSectionAndTopLevelKeyRejected) {
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[fluidd]\nrho0 = 1.0\n"); }), "unknown section [fluidd]");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("rho0 = 1.0\n"); }), "'rho0'");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("fluid = 3\n"); }), "'fluid' must be the table [fluid]");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[fluid.extra]\na = 1\n"); }), "unknown key 'fluid.extra'");
}

TEST(ConfigParse, IntegerAcceptedForFloatKey) {
  const Config c = sph::parse_config("[fluid]\nrho0 = 998\nB = 100\n");
  EXPECT_EQ(c.fluid.rho0, 998.0);
  EXPECT_EQ(c.fluid.B, 100.0);
}

TEST(ConfigParse, IntegralFloatAcceptedForIntegerKeyButNotFraction) {
  const Config c = sph::parse_config("[packing]\nmax_steps = 1e4\n[particles]\nn_per_side = 12.0\n");
  EXPECT_EQ(c.packing.max_steps, 10000);
  EXPECT_EQ(c.particles.n_per_side, 12);
  const std::string msg = config_error([] { sph::parse_config("[particles]\nn_per_side = 1.5\n"); });
  EXPECT_CONTAINS(msg, "particles.n_per_side");
  EXPECT_CONTAINS(msg, "must be an integer");
  EXPECT_CONTAINS(msg, "1.5");
}

TEST(ConfigParse, WrongTypesRejectedWithKeyAndExpectedType) {
  std::string msg = config_error([] { sph::parse_config("[fluid]\nrho0 = \"heavy\"\n"); });
  EXPECT_CONTAINS(msg, "fluid.rho0");
  EXPECT_CONTAINS(msg, "must be a float");
  EXPECT_CONTAINS(msg, "string \"heavy\"");
  EXPECT_CONTAINS(msg, "input:2");
  msg = config_error([] { sph::parse_config("[run]\nallow_long = 1\n"); });
  EXPECT_CONTAINS(msg, "run.allow_long");
  EXPECT_CONTAINS(msg, "must be a boolean");
  msg = config_error([] { sph::parse_config("[output]\nfile = 3\n"); });
  EXPECT_CONTAINS(msg, "output.file");
  EXPECT_CONTAINS(msg, "must be a string");
  msg = config_error([] { sph::parse_config("[shear]\nshear_rate = [1.0, 2.0]\n"); });
  EXPECT_CONTAINS(msg, "shear.shear_rate");
  EXPECT_CONTAINS(msg, "an array");
  msg = config_error([] { sph::parse_config("[packing]\nseed = true\n"); });
  EXPECT_CONTAINS(msg, "packing.seed");
  EXPECT_CONTAINS(msg, "must be an integer");
}

TEST(ConfigParse, SyntaxErrorNamesOriginAndLine) {
  const std::string msg = config_error([] { sph::parse_config("[fluid]\nrho0 = 1000.0\nB = = 3\n", "case.toml"); });
  EXPECT_CONTAINS(msg, "case.toml:3");
  EXPECT_CONTAINS(msg, "TOML syntax error");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[fluid]\nrho0 = 1.0\nrho0 = 2.0\n", "dup.toml"); }),
                  "dup.toml:3");
}

TEST(ConfigParse, RangeErrorFromFileNamesOrigin) {
  const std::string msg = config_error([] { sph::parse_config("[fluid]\nrho0 = -5\n", "bad.toml"); });
  EXPECT_CONTAINS(msg, "bad.toml");
  EXPECT_CONTAINS(msg, "fluid.rho0 = -5.0");
}

TEST(ConfigLoad, MissingFileRejected) {
  EXPECT_CONTAINS(config_error([] { sph::load_config_file("/nonexistent/dir/x.toml"); }), "/nonexistent/dir/x.toml");
}

// ---- Validation ----------------------------------------------------------------------------------------

struct RangeCase {
  std::vector<std::string> overrides;
  std::string key_and_value;  // "key = value" as the message shows it
  std::string range;          // the allowed range as the message shows it
};

TEST(ConfigValidate, OutOfRangeMessagesNameKeyValueAndRange) {
  const std::vector<RangeCase> cases = {
      {{"particles.n_per_side=2"}, "particles.n_per_side = 2", "[3, 200]"},
      {{"particles.n_per_side=201"}, "particles.n_per_side = 201", "[3, 200]"},
      {{"particles.spacing=0"}, "particles.spacing = 0.0", "0 < spacing <= 1 m"},
      {{"particles.spacing=1.5"}, "particles.spacing = 1.5", "0 < spacing <= 1 m"},
      {{"particles.h_over_s=0"}, "particles.h_over_s = 0.0", "(0, 3]"},
      {{"particles.n_per_side=200", "particles.h_over_s=3.5"}, "particles.h_over_s = 3.5", "(0, 3]"},
      {{"fluid.rho0=0"}, "fluid.rho0 = 0.0", "> 0"},
      {{"fluid.eos_exponent=0.5"}, "fluid.eos_exponent = 0.5", "[1, 15]"},
      {{"fluid.eos_exponent=20"}, "fluid.eos_exponent = 20.0", "[1, 15]"},
      {{"fluid.B=-1"}, "fluid.B = -1.0", "> 0"},
      {{"fluid.eta0=-0.1"}, "fluid.eta0 = -0.1", ">= 0"},
      {{"fluid.xi=0"}, "fluid.xi = 0.0", "> 0"},
      {{"fluid.epsilon=0"}, "fluid.epsilon = 0.0", "(0, 1]"},
      {{"fluid.epsilon=1.01"}, "fluid.epsilon = 1.01", "(0, 1]"},
      {{"shear.shear_rate=-1"}, "shear.shear_rate = -1.0", ">= 0"},
      {{"shear.total_strain=0"}, "shear.total_strain = 0.0", "(0, 1e6]"},
      {{"shear.total_strain=2e6"}, "shear.total_strain = 2000000.0", "(0, 1e6]"},
      {{"packing.perturbation=0.6"}, "packing.perturbation = 0.6", "[0, 0.5]"},
      {{"packing.seed=-1"}, "packing.seed = -1", ">= 0"},
      {{"packing.tolerance=0"}, "packing.tolerance = 0.0", "(0, 1)"},
      {{"packing.tolerance=1"}, "packing.tolerance = 1.0", "(0, 1)"},
      {{"packing.max_steps=0"}, "packing.max_steps = 0", "[1, 1e9]"},
      {{"packing.max_steps=2e9"}, "packing.max_steps = 2000000000", "[1, 1e9]"},
      {{"output.sample_every=0"}, "output.sample_every = 0", ">= 1"},
      {{"output.snapshot_every=-1"}, "output.snapshot_every = -1", ">= 0"},
      {{"run.step_limit=0"}, "run.step_limit = 0", ">= 1"},
  };
  for (const RangeCase& rc : cases) {
    SCOPED_TRACE(rc.overrides.back());
    const Config c = with_overrides(rc.overrides);
    const std::string msg = config_error([&] { sph::validate(c); });
    EXPECT_CONTAINS(msg, rc.key_and_value);
    EXPECT_CONTAINS(msg, rc.range);
  }
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"output.file=\"\""})); }), "output.file");
}

TEST(ConfigValidate, BoundaryValuesAccepted) {
  const std::vector<std::vector<std::string>> ok = {
      {"particles.n_per_side=3", "particles.h_over_s=0.7"},
      {"particles.n_per_side=200"},
      {"particles.spacing=1", "shear.shear_rate=1e-4"},
      {"particles.n_per_side=13", "particles.h_over_s=3"},
      {"fluid.eos_exponent=1"},
      {"fluid.eos_exponent=15"},
      {"fluid.eta0=0"},
      {"fluid.epsilon=1"},
      {"shear.shear_rate=0"},
      {"shear.total_strain=1e6"},
      {"packing.start=lattice", "packing.perturbation=0.5"},
      {"shear.pre_strain=1e6"},
      {"packing.seed=0"},
      {"packing.max_steps=1", "output.snapshot_every=0", "output.sample_every=1", "run.step_limit=1"},
      {"packing.max_steps=1e9"},
  };
  for (const auto& overrides : ok) {
    SCOPED_TRACE(overrides.back());
    EXPECT_NO_THROW(sph::validate(with_overrides(overrides)));
  }
}

// The method's range (check_method_range): Ma, the strain per step and the samples of the averaging window,
// each refused with its numbers; values just inside pass.
TEST(ConfigValidate, MethodRangeRefusedWithTheNumbers) {
  // Ma = 1e5 * 1e-4 / sqrt(7 * 0.01 / 1000) = 1195.
  std::string msg = config_error(
      [] { sph::validate(with_overrides({"fluid.B=0.01", "shear.shear_rate=1e5", "fluid.eta0=0.001"})); });
  EXPECT_CONTAINS(msg, "Ma = shear_rate s / c = 1195 is outside the method's range (Ma <= 0.3");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"fluid.B=1e-300"})); }), "Ma = shear_rate s / c = 1.195e+150");
  // Ma = 0.25 at h = s without viscosity: dt = 0.25 h / c, so shear_rate dt = 0.0625.
  const double c = std::sqrt(7.0 * 400.0 / 1000.0);
  const std::string rate = fmt::format("shear.shear_rate={:.17g}", 0.25 * c / 1e-4);
  msg = config_error([&] { sph::validate(with_overrides({"fluid.eta0=0", rate})); });
  EXPECT_CONTAINS(msg, "shears the cell by shear_rate dt = 0.0625, above the method's 0.05");
  const std::string rate_ok = fmt::format("shear.shear_rate={:.17g}", 0.199 * c / 1e-4);  // 0.04975
  EXPECT_NO_THROW(sph::validate(with_overrides({"fluid.eta0=0", rate_ok, "shear.total_strain=50"})));
  // The default case: 10000 steps to strain 50, sample_every 10: the window (strain 25..50) holds 500 samples.
  EXPECT_NO_THROW(sph::validate(with_overrides({"run.min_window_samples=500"})));
  msg = config_error([] { sph::validate(with_overrides({"run.min_window_samples=501"})); });
  EXPECT_CONTAINS(msg, "holds about 500 stress samples at output.sample_every = 10, fewer than run.min_window_samples = 501");
  msg = config_error([] { sph::validate(with_overrides({"shear.total_strain=0.5"})); });
  EXPECT_CONTAINS(msg, "holds about 5 stress samples");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"run.min_window_samples=1"})); }), "[2, 1e9]");
  // No shear rate: no run length, left to `run` (it refuses with its own message).
  EXPECT_NO_THROW(sph::validate(with_overrides({"shear.shear_rate=0"})));
}

// Bytes the TOML parser (toml++ 3.3) must not see are refused first (toml_text::unparseable_byte): a control
// character, and U+00A1..U+0499 outside a comment, on which the parser has undefined behaviour (found by
// fuzz/fuzz_config.cpp); in a basic string the \u escape gives the same character.
TEST(ConfigParse, BytesTheTomlParserCannotReadAreRefusedFirst) {
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[output]\nfile = \"x.h5\" \xc3\xa9\n", "u.toml"); }),
                  "u.toml: TOML syntax error at line 2, column 15: the character U+00E9");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[output]\nfile = \"r\xc3\xa9s.h5\"\n", "u.toml"); }),
                  "write it as \\u00E9");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[\x11output]\n", "c.toml"); }),
                  "line 1, column 2: the control character U+0011");
  // Allowed: the escape, Latin-1 in a comment, characters above U+0499 in strings.
  EXPECT_EQ(sph::parse_config("[output]\nfile = \"r\\u00E9s.h5\"\n", "u.toml").output.file, "r\xc3\xa9s.h5");
  EXPECT_NO_THROW(sph::parse_config("# caf\xc3\xa9\n[fluid]\neta0 = 0.1 # \xce\xb7\n", "u.toml"));
  EXPECT_EQ(sph::parse_config("[output]\nfile = \"\xe6\xb5\x81.h5\"\n", "u.toml").output.file, "\xe6\xb5\x81.h5");
  // Every input of the fuzz corpus is refused with a message or read (never a crash); the ones below must be
  // refused.
  for (const auto& e : std::filesystem::directory_iterator(SPHSHEAR_SOURCE_DIR "/tests/fuzz-corpus/config")) {
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    const std::string name = e.path().filename().string();
    bool refused = false;
    try {
      sph::validate(sph::parse_config(text.str(), name));
    } catch (const ConfigError&) {
      refused = true;
    }
    for (const char* must : {"found-", "bad-mach", "bad-tiny-B", "bad-latin1", "bad-sweep", "bad-laws"}) {
      if (name.rfind(must, 0) == 0) {
        EXPECT_TRUE(refused) << name;
      }
    }
  }
}

TEST(ConfigValidate, CheckpointKeys) {
  EXPECT_EQ(sph::default_config().output.checkpoint_every, 0);
  EXPECT_EQ(sph::default_config().output.checkpoint_seconds, 120.0);
  EXPECT_NO_THROW(sph::validate(with_overrides({"output.checkpoint_every=500", "output.checkpoint_seconds=0"})));
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"output.checkpoint_every=-1"})); }),
                  "output.checkpoint_every");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"output.checkpoint_seconds=-5.0"})); }),
                  "output.checkpoint_seconds");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"output.checkpoint_seconds=nan"})); }),
                  "output.checkpoint_seconds");
}

TEST(ConfigValidate, LeesEdwardsMinimumImageNeedsTwoHBelowHalfBox) {
  // n = 4, h = s: 2h = 2 s is not below L/2 = 2 s.
  const std::string msg = config_error([] { sph::validate(with_overrides({"particles.n_per_side=4"})); });
  EXPECT_CONTAINS(msg, "2h < L/2");
  EXPECT_CONTAINS(msg, "2*1.0 = 2.0 is not below 4/2 = 2.0");
  // n = 10, h = 2.5 s: 5 s is not below 5 s.
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"particles.h_over_s=2.5"})); }),
                  "2*2.5 = 5.0 is not below 10/2 = 5.0");
  EXPECT_NO_THROW(sph::validate(with_overrides({"particles.n_per_side=5"})));
  EXPECT_NO_THROW(sph::validate(with_overrides({"particles.h_over_s=2.4"})));
}

TEST(ConfigValidate, NeighborSkinRangeAndEffectiveValue) {
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"run.neighbor_skin=-0.1"})); }), "run.neighbor_skin");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"run.neighbor_skin=1.5"})); }), "[0, 1]");
  EXPECT_NO_THROW(sph::validate(with_overrides({"run.neighbor_skin=0"})));
  // n = 10, h = s: room (L/2)/h - 2 = 3, so the default 0.3 is used as given.
  EXPECT_EQ(sph::effective_neighbor_skin(with_overrides({})), 0.3);
  // n = 10, h = 2.4 s: room 5/2.4 - 2 = 0.0833..., skin reduced to 0.99 of it.
  EXPECT_DOUBLE_EQ(sph::effective_neighbor_skin(with_overrides({"particles.h_over_s=2.4"})), 0.99 * (5.0 / 2.4 - 2.0));
  EXPECT_EQ(sph::effective_neighbor_skin(with_overrides({"run.neighbor_skin=0"})), 0.0);
}

TEST(ConfigValidate, NonFiniteDoublesRejectedByName) {
  Config c;
  c.fluid.eta0 = std::numeric_limits<double>::quiet_NaN();
  std::string msg = config_error([&] { sph::validate(c); });
  EXPECT_CONTAINS(msg, "fluid.eta0 = nan");
  EXPECT_CONTAINS(msg, "not a finite number");

  c = Config{};
  c.shear.total_strain = std::numeric_limits<double>::infinity();
  EXPECT_CONTAINS(config_error([&] { sph::validate(c); }), "shear.total_strain = inf");

  // The same from TOML text (nan and inf are valid TOML floats) and from an override.
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[fluid]\nB = nan\n"); }), "fluid.B = nan");
  EXPECT_CONTAINS(config_error([] { sph::parse_config("[shear]\nshear_rate = +inf\n"); }), "shear.shear_rate = inf");
  EXPECT_CONTAINS(config_error([] { sph::validate(with_overrides({"fluid.rho0=-inf"})); }), "fluid.rho0 = -inf");
}

TEST(Config, PairList) {
  EXPECT_EQ(with_overrides({}).run.pair_list, "auto");
  EXPECT_TRUE(sph::uses_half_list(with_overrides({}), true));
  EXPECT_FALSE(sph::uses_half_list(with_overrides({}), false));
  EXPECT_TRUE(sph::uses_half_list(with_overrides({"run.pair_list=half"}), false));
  EXPECT_FALSE(sph::uses_half_list(with_overrides({"run.pair_list=full"}), true));
  const std::string e = config_error([] { sph::validate(with_overrides({"run.pair_list=twice"})); });
  EXPECT_CONTAINS(e, "run.pair_list");
  EXPECT_CONTAINS(e, "\"twice\"");
  EXPECT_CONTAINS(e, "\"auto\", \"half\" or \"full\"");
  const sph::Config c = with_overrides({"run.pair_list=full"});
  EXPECT_EQ(sph::parse_config(sph::to_toml(c)).run.pair_list, "full");
}

// ---- Overrides -----------------------------------------------------------------------------------------

TEST(ConfigOverrides, NumbersBoolsAndStrings) {
  const Config c = with_overrides({
      "fluid.eta0=1e-5",
      "particles.n_per_side=12",
      "packing.max_steps=1e4",
      "fluid.rho0=998",
      " shear.shear_rate = 500.5 ",
      "run.allow_long=true",
      "output.file=out/run-2.h5",
      "packing.seed=7",
  });
  EXPECT_EQ(c.fluid.eta0, 1e-5);
  EXPECT_EQ(c.particles.n_per_side, 12);
  EXPECT_EQ(c.packing.max_steps, 10000);
  EXPECT_EQ(c.fluid.rho0, 998.0);
  EXPECT_EQ(c.shear.shear_rate, 500.5);
  EXPECT_TRUE(c.run.allow_long);
  EXPECT_EQ(c.output.file, "out/run-2.h5");
  EXPECT_EQ(c.packing.seed, 7);
  EXPECT_EQ(c.fluid.B, 400.0);  // untouched
  EXPECT_NO_THROW(sph::validate(c));
}

TEST(ConfigOverrides, QuotedAndBareStrings) {
  EXPECT_EQ(with_overrides({"output.file=\"x.h5\""}).output.file, "x.h5");
  EXPECT_EQ(with_overrides({"output.file='C:\\runs\\y.h5'"}).output.file, "C:\\runs\\y.h5");
  EXPECT_EQ(with_overrides({"output.file=\"a\\tb.h5\""}).output.file, "a\tb.h5");
  EXPECT_EQ(with_overrides({"output.file=run.h5"}).output.file, "run.h5");
  EXPECT_EQ(with_overrides({"output.file=2024"}).output.file, "2024");  // a bare value is taken literally
  EXPECT_EQ(with_overrides({"output.file=a=b.h5"}).output.file, "a=b.h5");  // split at the first '='
  EXPECT_CONTAINS(config_error([] { with_overrides({"output.file=\"unterminated"}); }), "not a valid TOML value");
}

TEST(ConfigOverrides, LaterOverrideWins) {
  EXPECT_EQ(with_overrides({"fluid.eta0=0.2", "fluid.eta0=0.3"}).fluid.eta0, 0.3);
  EXPECT_FALSE(with_overrides({"run.allow_long=true", "run.allow_long=false"}).run.allow_long);
}

TEST(ConfigOverrides, UnknownKeysAndBadSyntaxRejectedNamingTheOverride) {
  std::string msg = config_error([] { with_overrides({"fluid.etta0=1"}); });
  EXPECT_CONTAINS(msg, "override 'fluid.etta0=1'");
  EXPECT_CONTAINS(msg, "unknown key 'fluid.etta0'");
  EXPECT_CONTAINS(msg, "allowed keys of [fluid]: rho0");
  EXPECT_CONTAINS(config_error([] { with_overrides({"fluidd.rho0=1"}); }), "unknown section [fluidd]");
  EXPECT_CONTAINS(config_error([] { with_overrides({"eta0=1"}); }), "not of the form section.key");
  EXPECT_CONTAINS(config_error([] { with_overrides({"fluid.eta0"}); }), "override 'fluid.eta0': expected the form");
  msg = config_error([] { with_overrides({"fluid.eta0=1..2"}); });
  EXPECT_CONTAINS(msg, "override 'fluid.eta0=1..2'");
  EXPECT_CONTAINS(msg, "not a valid TOML value");
  EXPECT_CONTAINS(config_error([] { with_overrides({"fluid.eta0="}); }), "missing value");
  EXPECT_CONTAINS(config_error([] { with_overrides({"fluid.eta0=1\n[run]\nallow_long=true"}); }),
                  "not a single TOML value");
}

TEST(ConfigOverrides, TypeErrorsNameKeyAndType) {
  std::string msg = config_error([] { with_overrides({"particles.n_per_side=1.5"}); });
  EXPECT_CONTAINS(msg, "override 'particles.n_per_side=1.5'");
  EXPECT_CONTAINS(msg, "must be an integer");
  msg = config_error([] { with_overrides({"run.allow_long=yes"}); });
  EXPECT_CONTAINS(msg, "override 'run.allow_long=yes'");
  EXPECT_CONTAINS(msg, "key 'run.allow_long' expects a boolean (true or false)");
  msg = config_error([] { with_overrides({"run.allow_long=1"}); });
  EXPECT_CONTAINS(msg, "key 'run.allow_long' must be a boolean");
  msg = config_error([] { with_overrides({"fluid.B=\"stiff\""}); });
  EXPECT_CONTAINS(msg, "key 'fluid.B' must be a float");
}

TEST(ConfigOverrides, RangesAreLeftToValidate) {
  // An intermediate state may be out of range; validate() after all overrides decides.
  Config c;
  EXPECT_NO_THROW(sph::apply_overrides(c, {"particles.n_per_side=2"}));
  EXPECT_EQ(c.particles.n_per_side, 2);
  EXPECT_THROW(sph::validate(c), ConfigError);
  sph::apply_overrides(c, {"particles.n_per_side=8"});
  EXPECT_NO_THROW(sph::validate(c));
}

// ---- TOML round trip -------------------------------------------------------------------------------------

TEST(ConfigToToml, DefaultRoundTripsExactly) {
  const Config c = sph::default_config();
  const std::string text = sph::to_toml(c);
  expect_same(sph::parse_config(text, "to_toml"), c);
  EXPECT_EQ(sph::to_toml(sph::parse_config(text)), text);
  // Floats stay floats in TOML, integers stay integers.
  EXPECT_CONTAINS(text, "\nrho0 = 1000.0\n");
  EXPECT_CONTAINS(text, "\nshear_rate = 1000.0\n");
  EXPECT_CONTAINS(text, "\nB = 400.0\n");
  EXPECT_CONTAINS(text, "\nn_per_side = 10\n");
  EXPECT_CONTAINS(text, "\nallow_long = false\n");
  EXPECT_CONTAINS(text, "\nfile = \"run.h5\"\n");
  for (const char* section : {"[particles]", "[fluid]", "[shear]", "[packing]", "[output]", "[run]"})
    EXPECT_CONTAINS(text, section);
  for (const std::string& key : sph::config_key_names())
    EXPECT_CONTAINS(text, "\n" + key.substr(key.find('.') + 1) + " = ");
}

TEST(ConfigToToml, AwkwardDoublesRoundTripExactly) {
  Config c;
  c.particles.n_per_side = 37;
  c.particles.spacing = 1e-5;
  c.particles.h_over_s = 1.0 / 3.0;
  c.fluid.rho0 = 0.1;
  c.fluid.eos_exponent = 7.000000000000001;  // one ulp above 7
  c.fluid.B = 1e300;
  c.fluid.eta0 = 0.1 + 0.2;  // 0.30000000000000004
  c.fluid.xi = 2.0 / 3.0;
  c.fluid.epsilon = 1e-300;
  c.shear.shear_rate = 5e-324;  // smallest subnormal
  c.shear.total_strain = 123456.78901234567;
  c.packing.start = "lattice";
  c.packing.perturbation = 1.0 / 3.0;
  c.packing.seed = 9007199254740993;  // 2^53 + 1: exact as an integer, not as a double
  c.packing.tolerance = 1e-16;
  c.packing.max_steps = 1000000000;
  c.output.file = "dir \"q\"\\back\tslash-\xC3\xBC.h5";
  c.output.sample_every = 3;
  c.output.snapshot_every = 1000;
  c.run.step_limit = 9223372036854775807;
  c.run.allow_long = true;
  ASSERT_NO_THROW(sph::validate(c));

  const std::string text = sph::to_toml(c);
  const Config back = sph::parse_config(text, "to_toml");
  expect_same(back, c);
  EXPECT_EQ(sph::to_toml(back), text);
  EXPECT_CONTAINS(text, "\nh_over_s = 0.3333333333333333\n");
  EXPECT_CONTAINS(text, "\neta0 = 0.30000000000000004\n");
  EXPECT_CONTAINS(text, "\nspacing = 1e-05\n");
}

TEST(ConfigToToml, ValuesSurviveThroughTheDerivedQuantities) {
  const Config c = with_overrides({"fluid.eta0=0.1", "particles.spacing=1e-5", "fluid.B=0.3333333333333333"});
  const sph::Derived a = sph::derive(c), b = sph::derive(sph::parse_config(sph::to_toml(c)));
  EXPECT_EQ(a.dt, b.dt);
  EXPECT_EQ(a.n_steps, b.n_steps);
  EXPECT_EQ(a.Ma, b.Ma);
}

// ---- Documentation ----------------------------------------------------------------------------------------

TEST(ConfigDocs, EveryKeyIsDocumented) {
  std::ifstream in(SPHSHEAR_SOURCE_DIR "/docs/input.md");
  ASSERT_TRUE(in) << "docs/input.md not found";
  std::stringstream doc;
  doc << in.rdbuf();
  const std::vector<std::string> keys = sph::config_key_names();
  EXPECT_EQ(keys.size(), 31u);
  for (const std::string& key : keys) {
    const std::string section = key.substr(0, key.find('.')), name = key.substr(key.find('.') + 1);
    EXPECT_CONTAINS(doc.str(), "[" + section + "]");
    EXPECT_CONTAINS(doc.str(), "| `" + name + "` |");
  }
}

}  // namespace

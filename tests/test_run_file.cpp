// The HDF5 layer: h5io wrapper, RunFileWriter round trip, readers and validate_run_file.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <limits>
#include <string>
#include <vector>

#include "io/config.hpp"
#include "io/h5io.hpp"
#include "io/run_file.hpp"
#include "io/run_record.hpp"
#include "io/file_safety.hpp"
#include "io/number_format.hpp"
#include "io/provenance.hpp"
#include "io/xdmf.hpp"

namespace {

using namespace sph;
namespace fs = std::filesystem;

constexpr double nan_value = std::numeric_limits<double>::quiet_NaN();

// A file name unique to this test and process under the system's temporary directory; removed at the end.
class TempFile {
 public:
  explicit TempFile(const std::string& tag) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = (fs::temp_directory_path() / ("sphshear_" + std::string(info->name()) + "_" + tag + "_" +
                                          std::to_string(::getpid()) + ".h5"))
                .string();
    fs::remove(path_);
  }
  ~TempFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

Tensor tensor(double base) {
  Tensor t;
  for (int k = 0; k < 9; ++k) t[k] = base + 0.125 * k;
  return t;
}

// A small header: default Config, hand-filled Derived (values chosen to be distinct, not physical).
RunHeader make_header() {
  RunHeader h;
  h.config.particles.n_per_side = 2;
  h.config.packing.seed = 42;
  h.config.packing.start = "lattice";
  h.config.packing.perturbation = 0.05;
  h.derived.s = 1.0e-4;
  h.derived.h = 1.1e-4;
  h.derived.L = 2.0e-4;
  h.derived.volume = 8.0e-12;
  h.derived.n_particles = 8;
  h.derived.mass = 1.0e-9;
  h.derived.sound_speed = 1.6733;
  h.derived.dt = 5.0e-6;
  h.derived.n_steps = 10000;
  h.derived.Re = 0.1;
  h.derived.Ma = 0.0598;
  h.derived.Re_system = 10.0;
  h.derived.Sigma_inert = 10.0;
  h.derived.Sigma_shear = 100.0;
  h.derived.Sigma_stiff = 2800.0;
  h.code_version = "0.1.0-test";
  h.kokkos_version = "3.4.1";
  h.execution_space = "Serial (1 thread)";
  h.created_utc = "2024-01-02T03:04:05Z";
  h.packing.steps = 123;
  h.packing.converged = true;
  h.packing.max_grad_gamma = 3.0e-11;
  h.packing.max_speed = 4.0e-11;
  h.packing.mean_gamma = 0.99997;
  h.packing.resting_pressure = -1.5;
  h.packing.resting_density_mean = 999.97;
  return h;
}

std::vector<Sample> make_samples(std::int64_t first, int count) {
  std::vector<Sample> out;
  for (int i = 0; i < count; ++i) {
    Sample s;
    s.step = first + 10 * i;
    s.time = 5.0e-6 * static_cast<double>(s.step);
    s.strain = 1000.0 * s.time;
    s.stress_kinetic = tensor(1.0 + i);
    s.stress_potential = tensor(-2.0 - i);
    s.stress_dissipative = tensor(0.1 * i);
    s.density_mean = 1000.0 - 0.01 * i;
    s.pressure_eos_mean = -0.5 + 0.25 * i;
    s.kinetic_energy_peculiar = 1.0e-12 * (i + 1);
    s.row_blocks = 1 + i % 2;
    out.push_back(s);
  }
  return out;
}

Snapshot make_snapshot(std::int64_t step, std::int64_t n) {
  Snapshot s;
  s.step = step;
  s.time = 5.0e-6 * static_cast<double>(step);
  s.strain = 1000.0 * s.time;
  s.lees_edwards_offset = 1.0e-5 * static_cast<double>(step % 7);
  s.n_particles = n;
  for (std::int64_t i = 0; i < 3 * n; ++i) {
    s.position.push_back(1.0e-6 * static_cast<double>(i) - 1.0e-4);
    s.velocity.push_back(0.01 * static_cast<double>(i));
    s.acceleration.push_back(-3.0 * static_cast<double>(i) + static_cast<double>(step));
  }
  for (std::int64_t i = 0; i < n; ++i) {
    s.density.push_back(1000.0 + static_cast<double>(i));
    s.pressure.push_back(0.5 * static_cast<double>(i) - 1.0);
  }
  s.stress_kinetic = tensor(7.0);
  s.stress_potential = tensor(-8.0);
  s.stress_dissipative = tensor(static_cast<double>(step));
  return s;
}

Results make_results() {
  Results r;
  r.S_kin = {0.012, 0.001};
  r.S_pot = {-0.5, 0.02};
  r.S_diss = {84.6, 0.3};
  r.S_tot = {84.1, 0.31};
  r.P_tot = {-1.25, 0.05};
  r.density_mean = {999.9, 1.0e-3};
  r.pressure_eos_mean = {-1.3, 0.04};
  r.I = {nan_value, nan_value};  // P_tot <= 0: no inertial number
  r.averaging_start_strain = 25.0;
  r.n_samples_averaged = 500;
  r.stress_kinetic_mean = tensor(0.5);
  r.stress_potential_mean = tensor(-1.5);
  r.stress_dissipative_mean = tensor(2.5);
  return r;
}

// Writes a complete file: header, samples in two batches, two snapshots, results, status "complete".
void write_complete_file(const std::string& path) {
  RunFileWriter w(path, make_header());
  w.append_samples(make_samples(0, 3));
  w.append_samples(make_samples(30, 2));
  w.write_snapshot(make_snapshot(0, 8));
  w.write_snapshot(make_snapshot(40, 8));
  w.write_results(make_results());
  w.set_status("complete");
}

// True if some problem line contains every one of the fragments.
bool reports(const std::vector<std::string>& problems, const std::vector<std::string>& fragments) {
  for (const std::string& p : problems) {
    bool all = true;
    for (const std::string& f : fragments) all = all && p.find(f) != std::string::npos;
    if (all) return true;
  }
  return false;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& l : lines) text += l + "\n";
  return text;
}

void expect_tensor_eq(const Tensor& a, const Tensor& b) {
  for (int k = 0; k < 9; ++k) EXPECT_EQ(a[k], b[k]) << "component " << k;
}

}  // namespace

TEST(RunFile, SnapshotNameIsTenDigitsZeroPadded) {
  EXPECT_EQ(snapshot_name(0), "0000000000");
  EXPECT_EQ(snapshot_name(12345), "0000012345");
  EXPECT_EQ(snapshot_name(9999999999LL), "9999999999");
  EXPECT_THROW(snapshot_name(-1), std::invalid_argument);
  EXPECT_THROW(snapshot_name(10000000000LL), std::invalid_argument);
}

TEST(RunFile, H5ioAttributesAndDatasetsRoundTrip) {
  TempFile tmp("h5io");
  {
    const h5::File f = h5::File::create(tmp.path());
    f.write_attribute("d", 2.5);
    f.write_attribute("nan", nan_value);
    f.write_attribute("i", std::int64_t{-7});
    f.write_attribute("vlen", std::string("Grüße, vlen"));
    f.write_attribute("fixed", std::string("fixed text"), h5::StringKind::Fixed);
    f.write_attribute("empty_fixed", std::string(), h5::StringKind::Fixed);
    f.write_attribute("d", 3.5);  // replaced
    const h5::Group g = f.create_group("g");
    g.write_dataset("m", std::vector<double>{1, 2, 3, 4, 5, 6}, h5::Shape{2, 3});
    g.write_dataset("k", std::vector<std::int64_t>{-1, 1LL << 40}, h5::Shape{2});
    const h5::Dataset e = g.create_extendible("e", h5::Numeric::Float64, h5::Shape{2}, 4);
    EXPECT_EQ(e.shape(), (h5::Shape{0, 2}));
    e.append_rows(std::vector<double>{1, 2, 3, 4, 5, 6});  // 3 rows
    e.append_rows(std::vector<double>{7, 8});               // crosses a chunk boundary at 4 rows
    e.append_rows(std::vector<double>{9, 10});
    EXPECT_THROW(e.append_rows(std::vector<double>{1, 2, 3}), std::invalid_argument);
    EXPECT_THROW(g.write_dataset("bad", std::vector<double>{1, 2, 3}, h5::Shape{2, 2}), std::invalid_argument);
  }
  const h5::File f = h5::File::open(tmp.path());
  EXPECT_EQ(f.read_attribute_double("d"), 3.5);
  EXPECT_TRUE(std::isnan(f.read_attribute_double("nan")));
  EXPECT_EQ(f.read_attribute_int64("i"), -7);
  EXPECT_EQ(f.read_attribute_double("i"), -7.0);  // converted by HDF5
  EXPECT_EQ(f.read_attribute_string("vlen"), "Grüße, vlen");
  EXPECT_EQ(f.read_attribute_string("fixed"), "fixed text");
  EXPECT_EQ(f.read_attribute_string("empty_fixed"), "");
  EXPECT_TRUE(f.attribute_type("vlen").variable_string);
  EXPECT_FALSE(f.attribute_type("fixed").variable_string);
  EXPECT_EQ(f.attribute_type("d").cls, h5::TypeInfo::Float);
  EXPECT_EQ(f.attribute_type("d").size, 8u);
  EXPECT_EQ(f.attribute_type("i").cls, h5::TypeInfo::Integer);
  EXPECT_TRUE(f.attribute_shape("d").empty());
  EXPECT_EQ(f.attribute_names(), (std::vector<std::string>{"d", "empty_fixed", "fixed", "i", "nan", "vlen"}));

  EXPECT_TRUE(f.has_link("g"));
  EXPECT_TRUE(f.has_link("/g/m"));
  EXPECT_FALSE(f.has_link("g/missing"));
  EXPECT_FALSE(f.has_link("missing/deeper/still"));
  EXPECT_TRUE(f.is_group("g"));
  EXPECT_FALSE(f.is_dataset("g"));
  EXPECT_TRUE(f.is_dataset("g/m"));
  EXPECT_EQ(f.open_group("g").link_names(), (std::vector<std::string>{"e", "k", "m"}));

  const h5::Dataset m = f.open_dataset("g/m");
  EXPECT_EQ(m.shape(), (h5::Shape{2, 3}));
  EXPECT_EQ(h5::describe(m.type()), "float64");
  EXPECT_EQ(m.path(), "/g/m");
  EXPECT_EQ(m.read_doubles(), (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(f.open_dataset("g/k").read_int64s(), (std::vector<std::int64_t>{-1, 1LL << 40}));
  const h5::Dataset e = f.open_dataset("g/e");
  EXPECT_EQ(e.shape(), (h5::Shape{5, 2}));
  EXPECT_EQ(e.read_doubles(), (std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
}

TEST(RunFile, H5ioErrorsNameTheObject) {
  TempFile tmp("errors");
  const h5::File f = h5::File::create(tmp.path());
  f.create_group("g");
  try {
    f.open_dataset("g/nothing");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("g/nothing"), std::string::npos) << what;
    EXPECT_NE(what.find(tmp.path()), std::string::npos) << what;
  }
  try {
    f.read_attribute_double("absent");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'absent'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(f.create_group("g"), std::runtime_error);  // exists already
  EXPECT_THROW(h5::File::open(tmp.path() + ".does-not-exist"), std::runtime_error);
}

TEST(RunFile, RoundTripOfEveryRecord) {
  TempFile tmp("roundtrip");
  const RunHeader header = make_header();
  const std::vector<Sample> batch1 = make_samples(0, 3), batch2 = make_samples(30, 2);
  const Snapshot snap0 = make_snapshot(0, 8), snap1 = make_snapshot(40, 8);
  const Results results = make_results();
  {
    RunFileWriter w(tmp.path(), header);
    EXPECT_EQ(w.path(), tmp.path());
    EXPECT_EQ(read_status(tmp.path()), "running");
    // A fresh file is already valid (not complete).
    EXPECT_TRUE(validate_run_file(tmp.path(), false).empty()) << joined(validate_run_file(tmp.path(), false));
    w.append_samples(batch1);
    w.append_samples({});
    w.append_samples(batch2);
    EXPECT_EQ(w.n_samples(), 5);
    w.write_snapshot(snap0);
    w.write_snapshot(snap1);
    EXPECT_THROW(w.write_snapshot(snap1), std::runtime_error);  // same step twice
    w.write_results(results);
    w.write_results(results);  // replaces
    EXPECT_EQ(read_status(tmp.path()), "running");
    w.set_status("complete");
    EXPECT_EQ(read_status(tmp.path()), "complete");
  }

  // Root attributes.
  const h5::File f = h5::File::open(tmp.path());
  EXPECT_EQ(f.read_attribute_string("schema"), "sphshear-run/1");
  EXPECT_EQ(f.read_attribute_string("code_version"), header.code_version);
  EXPECT_EQ(f.read_attribute_string("kokkos_version"), header.kokkos_version);
  EXPECT_EQ(f.read_attribute_string("execution_space"), header.execution_space);
  EXPECT_EQ(f.read_attribute_string("created_utc"), header.created_utc);
  EXPECT_EQ(f.read_attribute_string("input_toml"), to_toml(header.config));
  EXPECT_TRUE(f.attribute_type("status").variable_string);

  // Parameters (int64 attributes are really int64) and dimensionless numbers.
  const std::map<std::string, double> p = read_parameters(tmp.path());
  EXPECT_EQ(p.size(), 21u);  // the numeric ones: packing_start is a string
  EXPECT_EQ(p.at("pre_strain"), header.config.shear.pre_strain);
  EXPECT_EQ(f.open_group("parameters").read_attribute_string("packing_start"), header.config.packing.start);
  EXPECT_EQ(p.at("s"), header.derived.s);
  EXPECT_EQ(p.at("h"), header.derived.h);
  EXPECT_EQ(p.at("L"), header.derived.L);
  EXPECT_EQ(p.at("n_per_side"), 2.0);
  EXPECT_EQ(p.at("n_particles"), 8.0);
  EXPECT_EQ(p.at("mass"), header.derived.mass);
  EXPECT_EQ(p.at("rho0"), header.config.fluid.rho0);
  EXPECT_EQ(p.at("eos_exponent"), header.config.fluid.eos_exponent);
  EXPECT_EQ(p.at("B"), header.config.fluid.B);
  EXPECT_EQ(p.at("eta0"), header.config.fluid.eta0);
  EXPECT_EQ(p.at("xi"), header.config.fluid.xi);
  EXPECT_EQ(p.at("epsilon"), header.config.fluid.epsilon);
  EXPECT_EQ(p.at("shear_rate"), header.config.shear.shear_rate);
  EXPECT_EQ(p.at("total_strain"), header.config.shear.total_strain);
  EXPECT_EQ(p.at("dt"), header.derived.dt);
  EXPECT_EQ(p.at("n_steps"), 10000.0);
  EXPECT_EQ(p.at("seed"), 42.0);
  EXPECT_EQ(p.at("packing_perturbation"), 0.05);
  EXPECT_EQ(p.at("packing_tolerance"), header.config.packing.tolerance);
  EXPECT_EQ(p.at("packing_max_steps"), static_cast<double>(header.config.packing.max_steps));
  const h5::Group pg = f.open_group("parameters");
  for (const char* name : {"n_per_side", "n_particles", "n_steps", "seed", "packing_max_steps"})
    EXPECT_EQ(h5::describe(pg.attribute_type(name)), "int64") << name;
  EXPECT_EQ(h5::describe(pg.attribute_type("dt")), "float64");
  EXPECT_EQ(pg.read_attribute_int64("n_steps"), 10000);

  const std::map<std::string, double> dl = read_dimensionless(tmp.path());
  EXPECT_EQ(dl.size(), 6u);
  EXPECT_EQ(dl.at("Re"), 0.1);
  EXPECT_EQ(dl.at("Ma"), 0.0598);
  EXPECT_EQ(dl.at("Re_system"), 10.0);
  EXPECT_EQ(dl.at("Sigma_inert"), 10.0);
  EXPECT_EQ(dl.at("Sigma_shear"), 100.0);
  EXPECT_EQ(dl.at("Sigma_stiff"), 2800.0);

  const PackingOutcome po = read_packing(tmp.path());
  EXPECT_EQ(po.steps, 123);
  EXPECT_TRUE(po.converged);
  EXPECT_EQ(po.max_grad_gamma, header.packing.max_grad_gamma);
  EXPECT_EQ(po.max_speed, header.packing.max_speed);
  EXPECT_EQ(po.mean_gamma, header.packing.mean_gamma);
  EXPECT_EQ(po.resting_pressure, -1.5);
  EXPECT_EQ(po.resting_density_mean, header.packing.resting_density_mean);
  EXPECT_EQ(f.open_group("packing").read_attribute_int64("converged"), 1);

  // Time series: both batches in order, shapes n and n x 3 x 3.
  std::vector<Sample> expected = batch1;
  expected.insert(expected.end(), batch2.begin(), batch2.end());
  const std::vector<Sample> ts = read_timeseries(tmp.path());
  ASSERT_EQ(ts.size(), 5u);
  for (std::size_t i = 0; i < ts.size(); ++i) {
    SCOPED_TRACE("sample " + std::to_string(i));
    EXPECT_EQ(ts[i].step, expected[i].step);
    EXPECT_EQ(ts[i].time, expected[i].time);
    EXPECT_EQ(ts[i].strain, expected[i].strain);
    expect_tensor_eq(ts[i].stress_kinetic, expected[i].stress_kinetic);
    expect_tensor_eq(ts[i].stress_potential, expected[i].stress_potential);
    expect_tensor_eq(ts[i].stress_dissipative, expected[i].stress_dissipative);
    EXPECT_EQ(ts[i].density_mean, expected[i].density_mean);
    EXPECT_EQ(ts[i].pressure_eos_mean, expected[i].pressure_eos_mean);
    EXPECT_EQ(ts[i].kinetic_energy_peculiar, expected[i].kinetic_energy_peculiar);
    EXPECT_EQ(ts[i].row_blocks, expected[i].row_blocks);
  }
  const h5::Group tsg = f.open_group("timeseries");
  EXPECT_EQ(tsg.open_dataset("step").shape(), (h5::Shape{5}));
  EXPECT_EQ(h5::describe(tsg.open_dataset("step").type()), "int64");
  EXPECT_EQ(tsg.open_dataset("stress_potential").shape(), (h5::Shape{5, 3, 3}));
  EXPECT_EQ(tsg.open_dataset("kinetic_energy_peculiar").shape(), (h5::Shape{5}));
  EXPECT_EQ(h5::describe(tsg.open_dataset("row_blocks").type()), "int64");
  EXPECT_EQ(tsg.open_dataset("row_blocks").read_int64s(), (std::vector<std::int64_t>{1, 2, 1, 1, 2}));
  // Element [a][b] of a stored tensor is T_ab: row-major with axes x, y, z.
  const std::vector<double> raw = tsg.open_dataset("stress_kinetic").read_doubles();
  EXPECT_EQ(raw[9 * 4 + 3 * 0 + 2], batch2[1].stress_kinetic[2]);

  // Snapshots: padded names, attributes, arrays.
  EXPECT_EQ(f.open_group("snapshots").link_names(), (std::vector<std::string>{"0000000000", "0000000040"}));
  EXPECT_EQ(read_snapshot_steps(tmp.path()), (std::vector<std::int64_t>{0, 40}));
  EXPECT_EQ(f.open_dataset("snapshots/0000000040/position").shape(), (h5::Shape{8, 3}));
  EXPECT_EQ(f.open_dataset("snapshots/0000000040/density").shape(), (h5::Shape{8}));
  EXPECT_EQ(f.open_dataset("snapshots/0000000040/stress_kinetic").shape(), (h5::Shape{3, 3}));
  for (const Snapshot* want : {&snap0, &snap1}) {
    SCOPED_TRACE("snapshot " + std::to_string(want->step));
    const Snapshot got = read_snapshot(tmp.path(), want->step);
    EXPECT_EQ(got.step, want->step);
    EXPECT_EQ(got.time, want->time);
    EXPECT_EQ(got.strain, want->strain);
    EXPECT_EQ(got.lees_edwards_offset, want->lees_edwards_offset);
    EXPECT_EQ(got.n_particles, 8);
    EXPECT_EQ(got.position, want->position);
    EXPECT_EQ(got.velocity, want->velocity);
    EXPECT_EQ(got.acceleration, want->acceleration);
    EXPECT_EQ(got.density, want->density);
    EXPECT_EQ(got.pressure, want->pressure);
    expect_tensor_eq(got.stress_kinetic, want->stress_kinetic);
    expect_tensor_eq(got.stress_potential, want->stress_potential);
    expect_tensor_eq(got.stress_dissipative, want->stress_dissipative);
  }

  // Results, NaN preserved.
  const Results r = read_results(tmp.path());
  EXPECT_EQ(r.S_kin.value, results.S_kin.value);
  EXPECT_EQ(r.S_kin.stderr_, results.S_kin.stderr_);
  EXPECT_EQ(r.S_pot.value, results.S_pot.value);
  EXPECT_EQ(r.S_pot.stderr_, results.S_pot.stderr_);
  EXPECT_EQ(r.S_diss.value, results.S_diss.value);
  EXPECT_EQ(r.S_diss.stderr_, results.S_diss.stderr_);
  EXPECT_EQ(r.S_tot.value, results.S_tot.value);
  EXPECT_EQ(r.S_tot.stderr_, results.S_tot.stderr_);
  EXPECT_EQ(r.P_tot.value, results.P_tot.value);
  EXPECT_EQ(r.P_tot.stderr_, results.P_tot.stderr_);
  EXPECT_EQ(r.density_mean.value, results.density_mean.value);
  EXPECT_EQ(r.density_mean.stderr_, results.density_mean.stderr_);
  EXPECT_EQ(r.pressure_eos_mean.value, results.pressure_eos_mean.value);
  EXPECT_EQ(r.pressure_eos_mean.stderr_, results.pressure_eos_mean.stderr_);
  EXPECT_TRUE(std::isnan(r.I.value));
  EXPECT_TRUE(std::isnan(r.I.stderr_));
  EXPECT_EQ(r.averaging_start_strain, 25.0);
  EXPECT_EQ(r.n_samples_averaged, 500);
  expect_tensor_eq(r.stress_kinetic_mean, results.stress_kinetic_mean);
  expect_tensor_eq(r.stress_potential_mean, results.stress_potential_mean);
  expect_tensor_eq(r.stress_dissipative_mean, results.stress_dissipative_mean);
  EXPECT_EQ(h5::describe(f.open_group("results").attribute_type("n_samples_averaged")), "int64");

  const std::vector<std::string> problems = validate_run_file(tmp.path(), true);
  EXPECT_TRUE(problems.empty()) << joined(problems);
}

TEST(RunFile, StatusChanges) {
  TempFile tmp("status");
  RunFileWriter w(tmp.path(), make_header());
  EXPECT_EQ(read_status(tmp.path()), "running");
  w.set_status("failed: packing did not converge");
  EXPECT_EQ(read_status(tmp.path()), "failed: packing did not converge");
  w.set_status("running");
  EXPECT_EQ(read_status(tmp.path()), "running");
  EXPECT_THROW(w.set_status("done"), std::invalid_argument);
  EXPECT_THROW(w.set_status("failed: "), std::invalid_argument);
  EXPECT_EQ(read_status(tmp.path()), "running");

  // A running file is valid, but not complete.
  EXPECT_TRUE(validate_run_file(tmp.path(), false).empty());
  EXPECT_TRUE(reports(validate_run_file(tmp.path(), true), {"status", "running", "complete"}));
}

TEST(RunFile, RejectsRecordsOfTheWrongSize) {
  TempFile tmp("sizes");
  RunFileWriter w(tmp.path(), make_header());
  Snapshot s = make_snapshot(10, 8);
  s.n_particles = 7;
  EXPECT_THROW(w.write_snapshot(s), std::invalid_argument);
  s = make_snapshot(10, 8);
  s.velocity.pop_back();
  EXPECT_THROW(w.write_snapshot(s), std::invalid_argument);
  s = make_snapshot(10, 8);
  s.pressure.push_back(0.0);
  EXPECT_THROW(w.write_snapshot(s), std::invalid_argument);
  EXPECT_TRUE(read_snapshot_steps(tmp.path()).empty());
  EXPECT_NO_THROW(w.write_snapshot(make_snapshot(10, 8)));
}

TEST(RunFile, FlushLeavesAReadableFileOnDisk) {
  // Copy the bytes while the writer still holds the file open: after flush() the copy is a valid file with
  // everything appended so far, as after an interrupted run.
  TempFile tmp("flush"), copy("flush_copy");
  RunFileWriter w(tmp.path(), make_header());
  w.append_samples(make_samples(0, 4));
  w.write_snapshot(make_snapshot(0, 8));
  w.append_samples(make_samples(40, 3));
  w.flush();
  fs::copy_file(tmp.path(), copy.path(), fs::copy_options::overwrite_existing);
  EXPECT_TRUE(validate_run_file(copy.path(), false).empty()) << joined(validate_run_file(copy.path(), false));
  EXPECT_EQ(read_timeseries(copy.path()).size(), 7u);
  EXPECT_EQ(read_status(copy.path()), "running");
}

TEST(RunFile, ValidateReportsBrokenFiles) {
  TempFile tmp("broken");
  write_complete_file(tmp.path());
  ASSERT_TRUE(validate_run_file(tmp.path(), true).empty()) << joined(validate_run_file(tmp.path(), true));

  // Break the file with the plain C API: drop /results, shorten one time series, give a snapshot array the
  // wrong shape, store an int64 parameter as float64 and drop a root attribute.
  {
    const hid_t file = H5Fopen(tmp.path().c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    ASSERT_GE(H5Ldelete(file, "/results", H5P_DEFAULT), 0);

    ASSERT_GE(H5Ldelete(file, "/timeseries/density_mean", H5P_DEFAULT), 0);
    const hsize_t short_len[1] = {4};
    const std::vector<double> four(4, 1.0);
    hid_t space = H5Screate_simple(1, short_len, nullptr);
    hid_t dset = H5Dcreate2(file, "/timeseries/density_mean", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT,
                            H5P_DEFAULT);
    ASSERT_GE(dset, 0);
    H5Dwrite(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, four.data());
    H5Dclose(dset);
    H5Sclose(space);

    ASSERT_GE(H5Ldelete(file, "/snapshots/0000000040/velocity", H5P_DEFAULT), 0);
    const hsize_t wrong[2] = {8, 2};
    const std::vector<double> sixteen(16, 0.0);
    space = H5Screate_simple(2, wrong, nullptr);
    dset = H5Dcreate2(file, "/snapshots/0000000040/velocity", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT,
                      H5P_DEFAULT);
    ASSERT_GE(dset, 0);
    H5Dwrite(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, sixteen.data());
    H5Dclose(dset);
    H5Sclose(space);

    const hid_t params = H5Gopen2(file, "/parameters", H5P_DEFAULT);
    ASSERT_GE(H5Adelete(params, "seed"), 0);
    space = H5Screate(H5S_SCALAR);
    const double seed = 42.0;
    const hid_t attr = H5Acreate2(params, "seed", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(attr, H5T_NATIVE_DOUBLE, &seed);
    H5Aclose(attr);
    H5Sclose(space);
    H5Gclose(params);

    ASSERT_GE(H5Adelete(file, "kokkos_version"), 0);
    H5Fclose(file);
  }
  const std::vector<std::string> problems = validate_run_file(tmp.path(), true);
  EXPECT_TRUE(reports(problems, {"/results", "missing"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"/timeseries/density_mean", "(4)", "(5)"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"/snapshots/0000000040/velocity", "(8, 2)", "(8, 3)"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"seed", "/parameters", "int64"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"kokkos_version", "missing"})) << joined(problems);
  EXPECT_EQ(problems.size(), 5u) << joined(problems);

  // Without require_complete a "complete" file still needs its results.
  EXPECT_TRUE(reports(validate_run_file(tmp.path(), false), {"/results"}));
}

// validate reads every value: a NaN in a time series or in the last snapshot is damage, and so is a dataset
// whose data cannot be read.
TEST(RunFile, ValidateReadsEveryValue) {
  TempFile tmp("values");
  write_complete_file(tmp.path());
  ASSERT_TRUE(validate_run_file(tmp.path(), true).empty());
  {
    const hid_t file = H5Fopen(tmp.path().c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    for (const char* name : {"/timeseries/density_mean", "/snapshots/0000000040/position"}) {
      const hid_t dset = H5Dopen2(file, name, H5P_DEFAULT);
      ASSERT_GE(dset, 0);
      const hid_t space = H5Dget_space(dset);
      const hsize_t start[2] = {1, 0}, count[2] = {1, 1};
      H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
      const hid_t mem = H5Screate_simple(1, count, nullptr);
      const double bad = nan_value;
      ASSERT_GE(H5Dwrite(dset, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &bad), 0);
      H5Sclose(mem);
      H5Sclose(space);
      H5Dclose(dset);
    }
    H5Fclose(file);
  }
  const std::vector<std::string> problems = validate_run_file(tmp.path(), false);
  EXPECT_TRUE(reports(problems, {"/timeseries/density_mean", "non-finite", "element 1"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"/snapshots/0000000040/position", "non-finite", "element 3"})) << joined(problems);
  EXPECT_EQ(problems.size(), 2u) << joined(problems);
}

// /timeseries/row_blocks came after the first run files: a file without it is valid and reads as 0 (not
// recorded); a negative value is reported.
TEST(RunFile, RowBlocksColumnIsOptionalAndChecked) {
  TempFile tmp("row_blocks");
  write_complete_file(tmp.path());
  {
    const h5::File f = h5::File::open(tmp.path(), true);
    f.delete_link("timeseries/row_blocks");
  }
  EXPECT_TRUE(validate_run_file(tmp.path(), true).empty()) << joined(validate_run_file(tmp.path(), true));
  const std::vector<Sample> ts = read_timeseries(tmp.path());
  ASSERT_EQ(ts.size(), 5u);
  for (const Sample& s : ts) EXPECT_EQ(s.row_blocks, 0);
  EXPECT_EQ(ts[4].step, 40);

  TempFile bad("row_blocks_bad");
  {
    RunFileWriter w(bad.path(), make_header());
    std::vector<Sample> samples = make_samples(0, 3);
    samples[2].row_blocks = -1;
    w.append_samples(samples);
    w.write_results(make_results());
    w.write_snapshot(make_snapshot(20, 8));
    w.set_status("complete");
  }
  const std::vector<std::string> problems = validate_run_file(bad.path(), true);
  EXPECT_TRUE(reports(problems, {"/timeseries/row_blocks", "-1", "row 2"})) << joined(problems);
  EXPECT_EQ(problems.size(), 1u) << joined(problems);
}

TEST(RunFile, ValidateReportsMissingDatasetsAndSnapshots) {
  TempFile tmp("missing");
  {
    RunFileWriter w(tmp.path(), make_header());
    w.append_samples(make_samples(0, 2));
    w.write_results(make_results());
    w.set_status("complete");  // but no snapshot
  }
  {
    const h5::File f = h5::File::open(tmp.path(), true);
    f.delete_link("timeseries/stress_dissipative");
    f.open_group("snapshots").create_group("12");  // not a 10-digit name, and empty
  }
  const std::vector<std::string> problems = validate_run_file(tmp.path(), true);
  EXPECT_TRUE(reports(problems, {"missing dataset /timeseries/stress_dissipative"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"/snapshots/12", "10 digits"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"missing dataset /snapshots/12/position"})) << joined(problems);
  EXPECT_TRUE(reports(problems, {"missing attribute 'step' of /snapshots/12"})) << joined(problems);

  TempFile none("none");
  {
    RunFileWriter w(none.path(), make_header());
    w.write_results(make_results());
    w.set_status("complete");
  }
  EXPECT_TRUE(reports(validate_run_file(none.path(), true), {"no snapshot"}));
}

TEST(RunFile, ValidateReportsUnreadableFiles) {
  TempFile tmp("unreadable");
  const std::vector<std::string> missing = validate_run_file(tmp.path(), false);
  ASSERT_EQ(missing.size(), 1u);
  EXPECT_NE(missing[0].find(tmp.path()), std::string::npos) << missing[0];

  // An HDF5 file of some other kind: every group of the schema is missing, the schema attribute too.
  { h5::File::create(tmp.path()).write_attribute("schema", "something-else/3"); }
  const std::vector<std::string> other = validate_run_file(tmp.path(), false);
  EXPECT_TRUE(reports(other, {"schema", "something-else/3"})) << joined(other);
  EXPECT_TRUE(reports(other, {"missing group /timeseries"})) << joined(other);
}

// In a child process: the same problems as in-process for a file libhdf5 reads, and a problem (not a hang)
// for the damaged file of the fuzz corpus on which libhdf5 1.10.8 does not return (docs/fuzzing.md).
TEST(RunFile, ValidateInAChildProcessSurvivesAFileLibhdf5HangsOn) {
  const std::string good = std::string(SPHSHEAR_SOURCE_DIR) + "/tests/fuzz-corpus/hdf5/run.h5";
  EXPECT_EQ(validate_run_file_isolated(good, false, 60.0), validate_run_file(good, false));
  const std::string truncated = std::string(SPHSHEAR_SOURCE_DIR) + "/tests/fuzz-corpus/hdf5/bad-run-truncated.h5";
  EXPECT_EQ(validate_run_file_isolated(truncated, true, 60.0), validate_run_file(truncated, true));
  const std::string hang = std::string(SPHSHEAR_SOURCE_DIR) + "/tests/fuzz-corpus/hdf5/found-libhdf5-hang.h5";
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<std::string> problems = validate_run_file_isolated(hang, false, 3.0);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_FALSE(problems.empty());
  EXPECT_LT(seconds, 10.0);
  // Whichever way libhdf5 fails on it here (it loops in 1.10.8), the caller gets a problem and goes on.
  std::printf("[validate] damaged file: %s (%.1f s)\n", problems.front().c_str(), seconds);
}

namespace {

// Every dataset below `g`, with its path.
void collect_datasets(const h5::Group& g, const std::string& at, std::vector<std::pair<std::string, h5::Dataset>>& out) {
  for (const std::string& name : g.link_names()) {
    if (g.is_group(name))
      collect_datasets(g.open_group(name), at + name + "/", out);
    else if (g.is_dataset(name))
      out.emplace_back(at + name, g.open_dataset(name));
  }
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string text_of(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

// docs/hdf5-schema.md, "Conventions": every dataset carries its unit.
TEST(RunFile, EveryDatasetCarriesItsUnit) {
  TempFile tmp("units");
  {
    RunFileWriter w(tmp.path(), make_header());
    w.append_samples(make_samples(0, 3));
    w.write_snapshot(make_snapshot(0, 8));
    StructureSample x;
    x.bins = 4;
    x.g_r.assign(4, 1.0);
    w.append_structure(0, 0.0, x);
    w.write_results(make_results());
    w.set_status("complete");
  }
  const h5::File f = h5::File::open(tmp.path());
  std::vector<std::pair<std::string, h5::Dataset>> all;
  collect_datasets(f, "/", all);
  ASSERT_GE(all.size(), 30u);
  const std::map<std::string, std::string> expected = {
      {"/timeseries/time", "s"},           {"/timeseries/strain", "1"},
      {"/timeseries/stress_kinetic", "Pa"}, {"/timeseries/density_mean", "kg/m^3"},
      {"/timeseries/kinetic_energy_peculiar", "J"}, {"/snapshots/0000000000/position", "m"},
      {"/snapshots/0000000000/velocity", "m/s"},  {"/snapshots/0000000000/acceleration", "m/s^2"},
      {"/snapshots/0000000000/pressure", "Pa"},   {"/results/stress_potential_mean", "Pa"},
      {"/structure/g_r", "1"},              {"/particle_index", "1"}};
  std::size_t matched = 0;
  for (const auto& [path, d] : all) {
    ASSERT_TRUE(d.has_attribute("units")) << path << " has no units attribute";
    const auto it = expected.find(path);
    if (it != expected.end()) {
      EXPECT_EQ(d.read_attribute_string("units"), it->second) << path;
      ++matched;
    }
  }
  EXPECT_EQ(matched, expected.size());
  EXPECT_TRUE(validate_run_file(tmp.path(), true).empty()) << joined(validate_run_file(tmp.path(), true));
}

// The sidecar names the file by its name, lists exactly the snapshots in the file, and follows a run that is
// cut back to its checkpoint.
TEST(RunFile, XdmfSidecarFollowsTheSnapshots) {
  EXPECT_EQ(xdmf_sidecar_path("a/run.h5"), "a/run.xdmf");
  EXPECT_EQ(xdmf_sidecar_path("b.hdf5"), "b.xdmf");
  EXPECT_EQ(xdmf_sidecar_path("noext"), "noext.xdmf");
  EXPECT_EQ(xdmf_sidecar_path(".h5"), ".h5.xdmf");
  TempFile tmp("sidecar");
  const std::string sidecar = xdmf_sidecar_path(tmp.path());
  fs::remove(sidecar);
  {
    RunFileWriter w(tmp.path(), make_header());
    w.write_snapshot(make_snapshot(0, 8));
    EXPECT_FALSE(fs::exists(sidecar));  // not before keep_xdmf_sidecar()
    w.keep_xdmf_sidecar();
    EXPECT_EQ(w.xdmf_sidecar(), sidecar);
    for (const std::int64_t step : {40, 80}) {
      w.append_samples(make_samples(step - 30, 3));
      w.write_snapshot(make_snapshot(step, 8));
    }
    // The first two snapshots at once, later ones at most every 30 s or at the next flush.
    EXPECT_EQ(count_of(text_of(sidecar), "GridType=\"Uniform\""), 2u);
    w.flush();
    EXPECT_EQ(count_of(text_of(sidecar), "GridType=\"Uniform\""), 3u);
  }
  const std::string name = fs::path(tmp.path()).filename().string();
  std::string x = text_of(sidecar);
  EXPECT_EQ(x.find("<?xml"), 0u);
  EXPECT_EQ(count_of(x, "GridType=\"Uniform\""), 3u);
  EXPECT_EQ(count_of(x, "<Time Value="), 3u);
  EXPECT_EQ(count_of(x, ">" + name + ":/snapshots/0000000080/position<"), 1u);
  EXPECT_EQ(count_of(x, ">" + name + ":/particle_index<"), 1u);
  EXPECT_EQ(count_of(x, "<Attribute Name=\"lees_edwards_offset\""), 3u);
  // The document of the file read back is the one the writer kept.
  EXPECT_EQ(xdmf_document(read_xdmf_run(tmp.path(), sidecar)), x);
  // Cut back to step 40: the sidecar loses the snapshot of step 80.
  {
    RunFileWriter w = RunFileWriter::continue_after(tmp.path(), 40, 3, 0);
    w.keep_xdmf_sidecar();
  }
  x = text_of(sidecar);
  EXPECT_EQ(count_of(x, "GridType=\"Uniform\""), 2u);
  EXPECT_EQ(count_of(x, "/snapshots/0000000080/"), 0u);
  // A file in its place that sphshear did not write is refused and kept.
  { std::ofstream(sidecar) << "<?xml version=\"1.0\"?>\n<Xdmf/>\n"; }
  RunFileWriter w = RunFileWriter::continue_after(tmp.path(), 40, 3, 0);
  EXPECT_THROW(w.keep_xdmf_sidecar(), OutputError);
  EXPECT_EQ(text_of(sidecar), "<?xml version=\"1.0\"?>\n<Xdmf/>\n");
  EXPECT_THROW(xdmf_document(XdmfRun{}), std::invalid_argument);
  fs::remove(sidecar);
}

namespace {

// "2026-12-24T16:51:40Z".
bool is_iso_utc(const std::string& t) {
  if (t.size() != 20) return false;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const char want = i == 4 || i == 7 ? '-' : i == 10 ? 'T' : i == 13 || i == 16 ? ':' : i == 19 ? 'Z' : '0';
    if (want == '0' ? !(t[i] >= '0' && t[i] <= '9') : t[i] != want) return false;
  }
  return true;
}

// 40 hex digits, "-dirty" allowed after them, or "unknown".
bool is_commit(const std::string& c) {
  if (c == "unknown") return true;
  const std::string hex = c.substr(0, 40);
  const std::string rest = c.size() > 40 ? c.substr(40) : std::string();
  return hex.size() == 40 && hex.find_first_not_of("0123456789abcdef") == std::string::npos &&
         (rest.empty() || rest == "-dirty");
}

}  // namespace

// docs/hdf5-schema.md, "Root attributes": where the file came from.
TEST(RunFile, RootAttributesRecordTheProvenance) {
  EXPECT_TRUE(is_iso_utc("2026-12-24T16:51:40Z"));
  EXPECT_FALSE(is_iso_utc("2026-12-24 16:51:40Z"));
  EXPECT_TRUE(is_commit(std::string(40, 'a') + "-dirty"));
  EXPECT_FALSE(is_commit(std::string(39, 'a')));
  TempFile tmp("provenance");
  {
    RunFileWriter w(tmp.path(), make_header());
    const h5::File f = h5::File::open(tmp.path());
    EXPECT_FALSE(f.has_attribute("finished_utc"));
  }
  {
    const h5::File f = h5::File::open(tmp.path());
    EXPECT_TRUE(is_commit(f.read_attribute_string("git_commit"))) << f.read_attribute_string("git_commit");
    EXPECT_NE(f.read_attribute_string("command_line").find("sphshear_tests"), std::string::npos)
        << f.read_attribute_string("command_line");
    EXPECT_EQ(f.read_attribute_string("host"), host_name());
    EXPECT_TRUE(is_iso_utc(f.read_attribute_string("started_utc"))) << f.read_attribute_string("started_utc");
  }
  {
    RunFileWriter w = RunFileWriter::continue_after(tmp.path(), 0, 0, 0);
    w.set_status("complete");
  }
  const h5::File f = h5::File::open(tmp.path());
  EXPECT_TRUE(is_iso_utc(f.read_attribute_string("finished_utc")));
  EXPECT_TRUE(is_iso_utc(f.read_attribute_string("resumed_utc")));
  EXPECT_GE(f.read_attribute_string("finished_utc"), f.read_attribute_string("started_utc"));
}

// Tables round a value to the second significant digit of its standard error (src/io/number_format.hpp).
TEST(NumberFormat, ValuesAreRoundedToTheirErrors) {
  EXPECT_EQ(with_error(0.054089, 0.00073), "0.05409 ± 0.00073");
  EXPECT_EQ(with_error(1.02831, 0.0002), "1.02831 ± 0.00020");  // the error's zero is a digit too
  EXPECT_EQ(with_error(0.99999, 0.0073), "1.0000 ± 0.0073");  // the zeros are digits
  EXPECT_EQ(with_error(9.756e-5, 8.4e-6), "0.0000976 ± 0.0000084");
  EXPECT_EQ(with_error(123456.0, 12.0), "123456 ± 12");
  EXPECT_EQ(with_error(123456.0, 1200.0), "123500 ± 1200");
  EXPECT_EQ(with_error(-0.9426, 0.0016), "-0.9426 ± 0.0016");
  EXPECT_EQ(with_error(0.001, 0.02), "0.001 ± 0.020");  // below its error: at the error's decimal place
  EXPECT_EQ(with_error(3.2e-9, 4.1e-11), "3.200e-09 ± 4.1e-11");
  EXPECT_EQ(error_text(0.0), "0");
  EXPECT_EQ(error_text(-1.0), "?");
  EXPECT_EQ(with_error(5.0, std::nan("")), "5 ± ?");
  EXPECT_EQ(rounded_to_error(5.123456789, 0.0), "5.12346");  // no error: six digits
  EXPECT_EQ(rounded_to_error(std::nan(""), 0.1), "nan");
}

// A run killed while it wrote a batch can leave rows at the end of /timeseries that read as the fill value (the
// extent reached the disk, the index of the new chunk did not): a running file with such a tail is valid, and
// continuing it from a checkpoint drops the tail with every row after the checkpoint.
TEST(RunFile, RowsAKillLeftUnwrittenAreDroppedByTheContinuation) {
  TempFile tmp("torn");
  {
    RunFileWriter w(tmp.path(), make_header());
    w.append_samples(make_samples(0, 4));  // steps 0, 10, 20, 30
    w.write_snapshot(make_snapshot(0, 8));
  }
  {
    // The torn tail: five more rows in every column, never written.
    const h5::File f = h5::File::open(tmp.path(), true);
    const h5::Group ts = f.open_group("timeseries");
    for (const std::string& name : ts.link_names()) ts.open_dataset(name).set_rows(9);
  }
  EXPECT_EQ(read_timeseries(tmp.path()).back().step, 0);
  EXPECT_TRUE(validate_run_file(tmp.path(), false).empty()) << joined(validate_run_file(tmp.path(), false));
  {
    RunFileWriter w = RunFileWriter::continue_after(tmp.path(), 20, 3, 0);  // the checkpoint of step 20
    EXPECT_EQ(w.n_samples(), 3);
    w.append_samples(make_samples(30, 2));  // steps 30, 40
  }
  std::vector<std::int64_t> steps;
  for (const Sample& s : read_timeseries(tmp.path())) steps.push_back(s.step);
  EXPECT_EQ(steps, (std::vector<std::int64_t>{0, 10, 20, 30, 40}));
  EXPECT_TRUE(validate_run_file(tmp.path(), false).empty()) << joined(validate_run_file(tmp.path(), false));
  // In a file that is not running, such rows are a problem.
  {
    const h5::File f = h5::File::open(tmp.path(), true);
    for (const std::string& name : f.open_group("timeseries").link_names())
      f.open_group("timeseries").open_dataset(name).set_rows(7);
    f.write_attribute("status", "failed: a test");
  }
  const std::vector<std::string> problems = validate_run_file(tmp.path(), false);
  ASSERT_FALSE(problems.empty());
  EXPECT_NE(problems.front().find("not strictly increasing (row 5: 40 then 0)"), std::string::npos) << problems.front();
}

// The HDF5 run file (schema "sphshear-run/1", docs/hdf5-schema.md): writer, readers and validator.
#include "io/run_file.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <stdexcept>
#include <utility>

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>

#include "io/h5io.hpp"
#include "io/provenance.hpp"
#include "io/xdmf.hpp"

namespace sph {

namespace {

using h5::Shape;

// ---- The schema as tables, shared by the writer, the readers and the validator ------------------------

enum class Kind { Float64, Int64, String };

struct AttrSpec {
  const char* name;
  Kind kind;
};

const AttrSpec root_attrs[] = {
    {"schema", Kind::String},         {"code_version", Kind::String}, {"kokkos_version", Kind::String},
    {"execution_space", Kind::String}, {"created_utc", Kind::String}, {"input_toml", Kind::String},
    {"status", Kind::String},
};

const AttrSpec parameter_attrs[] = {
    {"s", Kind::Float64},
    {"h", Kind::Float64},
    {"L", Kind::Float64},
    {"n_per_side", Kind::Int64},
    {"n_particles", Kind::Int64},
    {"mass", Kind::Float64},
    {"rho0", Kind::Float64},
    {"eos_exponent", Kind::Float64},
    {"B", Kind::Float64},
    {"eta0", Kind::Float64},
    {"xi", Kind::Float64},
    {"epsilon", Kind::Float64},
    {"shear_rate", Kind::Float64},
    {"total_strain", Kind::Float64},
    {"dt", Kind::Float64},
    {"n_steps", Kind::Int64},
    {"seed", Kind::Int64},
    {"packing_perturbation", Kind::Float64},
    {"packing_tolerance", Kind::Float64},
    {"packing_max_steps", Kind::Int64},
};

const AttrSpec dimensionless_attrs[] = {
    {"Re", Kind::Float64},          {"Ma", Kind::Float64},          {"Re_system", Kind::Float64},
    {"Sigma_inert", Kind::Float64}, {"Sigma_shear", Kind::Float64}, {"Sigma_stiff", Kind::Float64},
};

const AttrSpec packing_attrs[] = {
    {"steps", Kind::Int64},          {"converged", Kind::Int64},        {"max_grad_gamma", Kind::Float64},
    {"max_speed", Kind::Float64},    {"mean_gamma", Kind::Float64},     {"resting_pressure", Kind::Float64},
    {"resting_density_mean", Kind::Float64},
};

const AttrSpec snapshot_attrs[] = {
    {"step", Kind::Int64},
    {"time", Kind::Float64},
    {"strain", Kind::Float64},
    {"lees_edwards_offset", Kind::Float64},
};

// One /timeseries dataset and the Sample member it holds: exactly one of the three pointers is set.
struct SeriesColumn {
  const char* name;
  std::int64_t Sample::*integer;
  double Sample::*scalar;
  Tensor Sample::*tensor;
};

const SeriesColumn series_columns[] = {
    {"step", &Sample::step, nullptr, nullptr},
    {"time", nullptr, &Sample::time, nullptr},
    {"strain", nullptr, &Sample::strain, nullptr},
    {"stress_kinetic", nullptr, nullptr, &Sample::stress_kinetic},
    {"stress_potential", nullptr, nullptr, &Sample::stress_potential},
    {"stress_dissipative", nullptr, nullptr, &Sample::stress_dissipative},
    {"density_mean", nullptr, &Sample::density_mean, nullptr},
    {"pressure_eos_mean", nullptr, &Sample::pressure_eos_mean, nullptr},
    {"kinetic_energy_peculiar", nullptr, &Sample::kinetic_energy_peculiar, nullptr},
    {"row_blocks", &Sample::row_blocks, nullptr, nullptr},
};
// Columns added after the first files were written: a file without them is still valid, and reads as 0.
bool optional_column(const SeriesColumn& col) { return std::string(col.name) == "row_blocks"; }

const std::pair<const char*, Tensor Snapshot::*> snapshot_tensors[] = {
    {"stress_kinetic", &Snapshot::stress_kinetic},
    {"stress_potential", &Snapshot::stress_potential},
    {"stress_dissipative", &Snapshot::stress_dissipative},
};
const std::pair<const char*, std::vector<double> Snapshot::*> snapshot_vectors[] = {
    {"position", &Snapshot::position},
    {"velocity", &Snapshot::velocity},
    {"acceleration", &Snapshot::acceleration},
};
const std::pair<const char*, std::vector<double> Snapshot::*> snapshot_scalars[] = {
    {"density", &Snapshot::density},
    {"pressure", &Snapshot::pressure},
};

// The `units` attribute of every dataset of a run file, by its name (docs/hdf5-schema.md): SI, "1" for a
// number without dimension (strains, counts, indices, order parameters).
const std::pair<const char*, const char*> dataset_units[] = {
    {"step", "1"}, {"time", "s"}, {"strain", "1"},
    {"stress_kinetic", "Pa"}, {"stress_potential", "Pa"}, {"stress_dissipative", "Pa"},
    {"stress_kinetic_mean", "Pa"}, {"stress_potential_mean", "Pa"}, {"stress_dissipative_mean", "Pa"},
    {"density_mean", "kg/m^3"}, {"pressure_eos_mean", "Pa"}, {"kinetic_energy_peculiar", "J"},
    {"row_blocks", "1"}, {"position", "m"}, {"velocity", "m/s"}, {"acceleration", "m/s^2"},
    {"density", "kg/m^3"}, {"pressure", "Pa"}, {"particle_index", "1"},
    {"layer_order", "1"}, {"layer_count", "1"}, {"Q6_global", "1"}, {"q6_mean", "1"}, {"coordination", "1"},
    {"g_r", "1"},
};

// Writes the `units` attribute of a dataset of a run file named `name` (std::logic_error for a name the table
// above lacks: every dataset has a unit).
void set_units(const h5::Dataset& d, const std::string& name) {
  for (const auto& [n, unit] : dataset_units)
    if (name == n) {
      d.write_attribute("units", unit);
      return;
    }
  throw std::logic_error("run file dataset '" + name + "' has no unit in run_file.cpp's dataset_units");
}

// Each estimate is stored as NAME and NAME_stderr.
const std::pair<const char*, Estimate Results::*> result_estimates[] = {
    {"S_kin", &Results::S_kin},
    {"S_pot", &Results::S_pot},
    {"S_diss", &Results::S_diss},
    {"S_tot", &Results::S_tot},
    {"P_tot", &Results::P_tot},
    {"density_mean", &Results::density_mean},
    {"pressure_eos_mean", &Results::pressure_eos_mean},
    {"I", &Results::I},
};
// The structure over the averaging window (optional: files written before it lack them).
const std::pair<const char*, double Results::*> result_structure[] = {
    {"structure_layer_order", &Results::layer_order},
    {"structure_Q6_global", &Results::Q6_global},
    {"structure_q6_mean", &Results::q6_mean},
    {"structure_coordination", &Results::coordination},
};
const std::pair<const char*, Tensor Results::*> result_tensors[] = {
    {"stress_kinetic_mean", &Results::stress_kinetic_mean},
    {"stress_potential_mean", &Results::stress_potential_mean},
    {"stress_dissipative_mean", &Results::stress_dissipative_mean},
};

const Shape tensor_shape{3, 3};

bool is_valid_status(const std::string& status) {
  static const std::string failed = "failed: ";
  return status == "running" || status == "complete" ||
         (status.size() > failed.size() && status.compare(0, failed.size(), failed) == 0);
}

}  // namespace

// ---- Writer -------------------------------------------------------------------------------------------

namespace {

// The columns of /structure: scalars per sample, then g_r (bins per row).
const char* const structure_double_columns[] = {"strain", "q6_mean", "Q6_global", "coordination", "layer_order"};
const char* const structure_int_columns[] = {"step", "layer_count"};

// Creates /structure in `root` with the sample's shape attributes, and appends rows to its datasets.
struct StructureWriter {
  std::vector<h5::Dataset> doubles, ints;
  h5::Dataset g_r;
  int bins = -1;
  std::int64_t rows = 0;
  // The /structure of an existing file, its rows cut to `keep`.
  void open(const h5::Group& root, std::int64_t keep) {
    const h5::Group g = root.open_group("structure");
    bins = static_cast<int>(g.read_attribute_int64("bins"));
    for (const char* c : structure_double_columns) doubles.push_back(g.open_dataset(c));
    for (const char* c : structure_int_columns) ints.push_back(g.open_dataset(c));
    g_r = g.open_dataset("g_r");
    g_r.set_rows(static_cast<hsize_t>(keep));
    for (const h5::Dataset& d : doubles) d.set_rows(static_cast<hsize_t>(keep));
    for (const h5::Dataset& d : ints) d.set_rows(static_cast<hsize_t>(keep));
    rows = keep;
  }
  void append(const h5::Group& root, std::int64_t step, double strain, const StructureSample& x) {
    if (bins < 0) {
      const h5::Group g = root.create_group("structure");
      g.write_attribute("r_max", x.r_max);
      g.write_attribute("bins", static_cast<std::int64_t>(x.bins));
      g.write_attribute("q6_cutoff", x.q6_cutoff);
      for (const char* c : structure_double_columns) {
        doubles.push_back(g.create_extendible(c, h5::Numeric::Float64, {}));
        set_units(doubles.back(), c);
      }
      for (const char* c : structure_int_columns) {
        ints.push_back(g.create_extendible(c, h5::Numeric::Int64, {}));
        set_units(ints.back(), c);
      }
      g_r = g.create_extendible("g_r", h5::Numeric::Float64, {static_cast<hsize_t>(x.bins)});
      set_units(g_r, "g_r");
      bins = x.bins;
    }
    if (x.bins != bins || x.g_r.size() != static_cast<std::size_t>(bins))
      throw std::invalid_argument("structure sample of step " + std::to_string(step) + " has " +
                                  std::to_string(x.g_r.size()) + " g(r) bins, the file has " + std::to_string(bins));
    const double d[] = {strain, x.q6_mean, x.Q6_global, x.coordination, x.layer_order};
    const std::int64_t i[] = {step, x.layer_count};
    for (std::size_t c = 0; c < doubles.size(); ++c) doubles[c].append_rows(&d[c], 1);
    for (std::size_t c = 0; c < ints.size(); ++c) ints[c].append_rows(&i[c], 1);
    g_r.append_rows(x.g_r.data(), 1);
    ++rows;
  }
};

}  // namespace

struct RunFileWriter::Impl {
  std::string path;
  h5::File file;  // declared first: destroyed after the datasets below
  std::int64_t n_particles = 0;
  std::int64_t n_samples = 0;
  std::vector<h5::Dataset> series;  // open /timeseries datasets, in the order of series_columns
  StructureWriter structure;
  XdmfRun xdmf;            // what the XDMF sidecar describes (the snapshots in the file)
  std::string xdmf_path;   // empty until keep_xdmf_sidecar()
  // The sidecar is rewritten whole, so a run with many snapshots rewrites it at most every
  // kXdmfSeconds (and at every flush, status change and close), not at every snapshot.
  static constexpr double kXdmfSeconds = 30.0;
  bool xdmf_pending = false;
  std::chrono::steady_clock::time_point xdmf_written{};
  void write_xdmf() {
    if (xdmf_path.empty()) return;
    write_xdmf_sidecar(xdmf_path, xdmf);
    xdmf_pending = false;
    xdmf_written = std::chrono::steady_clock::now();
  }
  void snapshot_added() {
    xdmf_pending = true;
    if (xdmf.snapshots.size() <= 2 ||
        std::chrono::duration<double>(std::chrono::steady_clock::now() - xdmf_written).count() >= kXdmfSeconds)
      write_xdmf();
  }
  void write_xdmf_if_pending() {
    if (xdmf_pending) write_xdmf();
  }
  ~Impl() {
    try {
      write_xdmf_if_pending();
    } catch (...) {  // a destructor does not throw; `sphshear xdmf RUN.h5` writes the sidecar again
    }
  }
};

namespace {

XdmfSnapshot xdmf_snapshot_of(const h5::Group& g) {
  XdmfSnapshot s;
  s.step = g.read_attribute_int64("step");
  s.time = g.read_attribute_double("time");
  s.strain = g.read_attribute_double("strain");
  s.lees_edwards_offset = g.read_attribute_double("lees_edwards_offset");
  return s;
}

}  // namespace

RunFileWriter::RunFileWriter(const std::string& path, const RunHeader& header) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.file = h5::File::create(path);
  m.n_particles = header.derived.n_particles;
  const Config& c = header.config;
  const Derived& d = header.derived;

  const h5::File& root = m.file;
  root.write_attribute("schema", run_file_schema);
  root.write_attribute("code_version", header.code_version);
  root.write_attribute("kokkos_version", header.kokkos_version);
  root.write_attribute("execution_space", header.execution_space);
  root.write_attribute("created_utc", header.created_utc);
  root.write_attribute("input_toml", to_toml(c));
  for (const auto& [name, value] : provenance_attributes()) root.write_attribute(name, value);
  root.write_attribute("status", "running");

  const h5::Group p = root.create_group("parameters");
  p.write_attribute("s", d.s);
  p.write_attribute("h", d.h);
  p.write_attribute("L", d.L);
  p.write_attribute("n_per_side", c.particles.n_per_side);
  p.write_attribute("n_particles", d.n_particles);
  p.write_attribute("mass", d.mass);
  p.write_attribute("rho0", c.fluid.rho0);
  p.write_attribute("eos_exponent", c.fluid.eos_exponent);
  p.write_attribute("B", c.fluid.B);
  p.write_attribute("eta0", c.fluid.eta0);
  p.write_attribute("xi", c.fluid.xi);
  p.write_attribute("epsilon", c.fluid.epsilon);
  p.write_attribute("shear_rate", c.shear.shear_rate);
  p.write_attribute("total_strain", c.shear.total_strain);
  p.write_attribute("dt", d.dt);
  p.write_attribute("n_steps", d.n_steps);
  p.write_attribute("seed", c.packing.seed);
  p.write_attribute("packing_perturbation", c.packing.perturbation);
  p.write_attribute("packing_tolerance", c.packing.tolerance);
  p.write_attribute("packing_max_steps", c.packing.max_steps);
  p.write_attribute("pre_strain", c.shear.pre_strain);
  p.write_attribute("packing_start", c.packing.start);
  p.write_attribute("kernel", c.fluid.kernel);
  p.write_attribute("viscosity", c.fluid.viscosity);

  const h5::Group dl = root.create_group("dimensionless");
  dl.write_attribute("Re", d.Re);
  dl.write_attribute("Ma", d.Ma);
  dl.write_attribute("Re_system", d.Re_system);
  dl.write_attribute("Sigma_inert", d.Sigma_inert);
  dl.write_attribute("Sigma_shear", d.Sigma_shear);
  dl.write_attribute("Sigma_stiff", d.Sigma_stiff);

  const PackingOutcome& po = header.packing;
  const h5::Group pk = root.create_group("packing");
  pk.write_attribute("steps", po.steps);
  pk.write_attribute("converged", std::int64_t{po.converged ? 1 : 0});
  pk.write_attribute("max_grad_gamma", po.max_grad_gamma);
  pk.write_attribute("max_speed", po.max_speed);
  pk.write_attribute("mean_gamma", po.mean_gamma);
  pk.write_attribute("resting_pressure", po.resting_pressure);
  pk.write_attribute("resting_density_mean", po.resting_density_mean);

  const h5::Group ts = root.create_group("timeseries");
  for (const SeriesColumn& col : series_columns) {
    const h5::Numeric type = col.integer != nullptr ? h5::Numeric::Int64 : h5::Numeric::Float64;
    m.series.push_back(ts.create_extendible(col.name, type, col.tensor != nullptr ? tensor_shape : Shape{}));
    set_units(m.series.back(), col.name);
  }
  root.create_group("snapshots");
  // The vertices of the XDMF sidecar: particle i is vertex i.
  std::vector<std::int64_t> index(static_cast<std::size_t>(m.n_particles));
  for (std::size_t i = 0; i < index.size(); ++i) index[i] = static_cast<std::int64_t>(i);
  set_units(root.write_dataset("particle_index", index, Shape{index.size()}), "particle_index");
  m.xdmf.n_particles = m.n_particles;
  m.xdmf.L = d.L;
  m.xdmf.shear_rate = c.shear.shear_rate;
  m.xdmf.has_particle_index = true;
  m.file.flush();
}

namespace {

// How many of the ascending `steps` are at most `step`.
// Rows of a series up to and including `step`: its leading rows while their steps increase and stay at or below
// `step`. A run killed while it wrote a batch can leave rows at the end of a series that read as HDF5's fill
// value, step 0 (the dataset's new extent reached the disk, the index of its new chunk did not); they end the
// count like any row after the checkpoint.
std::int64_t rows_up_to(const std::vector<std::int64_t>& steps, std::int64_t step) {
  std::size_t i = 0;
  while (i < steps.size() && steps[i] <= step && (i == 0 || steps[i] > steps[i - 1])) ++i;
  return static_cast<std::int64_t>(i);
}

}  // namespace

RunFileWriter RunFileWriter::continue_after(const std::string& path, std::int64_t step, std::int64_t timeseries_rows,
                                            std::int64_t structure_rows) {
  RunFileWriter w;
  w.impl_ = std::make_unique<Impl>();
  Impl& m = *w.impl_;
  m.path = path;
  m.file = h5::File::open(path, true);
  m.n_particles = m.file.open_group("parameters").read_attribute_int64("n_particles");
  const h5::Group ts = m.file.open_group("timeseries");
  const std::int64_t rows = rows_up_to(ts.open_dataset("step").read_int64s(), step);
  if (rows != timeseries_rows)
    throw std::runtime_error("'" + path + "' holds " + std::to_string(rows) + " /timeseries rows up to step " +
                             std::to_string(step) + ", its checkpoint recorded " + std::to_string(timeseries_rows));
  for (const SeriesColumn& col : series_columns) {
    m.series.push_back(ts.open_dataset(col.name));
    m.series.back().set_rows(static_cast<hsize_t>(rows));
  }
  m.n_samples = rows;
  if (m.file.has_link("structure")) {
    const std::int64_t kept =
        rows_up_to(m.file.open_group("structure").open_dataset("step").read_int64s(), step);
    if (kept != structure_rows)
      throw std::runtime_error("'" + path + "' holds " + std::to_string(kept) + " /structure rows up to step " +
                               std::to_string(step) + ", its checkpoint recorded " + std::to_string(structure_rows));
    m.structure.open(m.file, kept);
  } else if (structure_rows != 0) {
    throw std::runtime_error("'" + path + "' has no /structure, its checkpoint recorded " +
                             std::to_string(structure_rows) + " rows");
  }
  const h5::Group snapshots = m.file.open_group("snapshots");
  for (const std::string& name : snapshots.link_names())
    if (snapshots.open_group(name).read_attribute_int64("step") > step) snapshots.delete_link(name);
  const h5::Group p = m.file.open_group("parameters");
  m.xdmf.n_particles = m.n_particles;
  m.xdmf.L = p.read_attribute_double("L");
  m.xdmf.shear_rate = p.read_attribute_double("shear_rate");
  m.xdmf.has_particle_index = m.file.is_dataset("particle_index");
  for (const std::string& name : snapshots.link_names()) m.xdmf.snapshots.push_back(xdmf_snapshot_of(snapshots.open_group(name)));
  if (m.file.has_link("results")) m.file.delete_link("results");
  m.file.write_attribute("status", "running");
  m.file.write_attribute("resumed_utc", utc_now());
  if (m.file.has_attribute("finished_utc")) m.file.delete_attribute("finished_utc");
  m.file.flush();
  return w;
}

RunFileWriter::~RunFileWriter() = default;
RunFileWriter::RunFileWriter(RunFileWriter&&) noexcept = default;
RunFileWriter& RunFileWriter::operator=(RunFileWriter&&) noexcept = default;

RunFileWriter::Impl& RunFileWriter::impl() const {
  if (!impl_) throw std::logic_error("RunFileWriter used after it was moved from");
  return *impl_;
}

void RunFileWriter::append_samples(const std::vector<Sample>& samples) {
  Impl& m = impl();
  if (samples.empty()) return;
  const hsize_t n = samples.size();
  for (std::size_t c = 0; c < std::size(series_columns); ++c) {
    const SeriesColumn& col = series_columns[c];
    if (col.integer != nullptr) {
      std::vector<std::int64_t> column;
      column.reserve(n);
      for (const Sample& s : samples) column.push_back(s.*col.integer);
      m.series[c].append_rows(column.data(), n);
    } else if (col.scalar != nullptr) {
      std::vector<double> column;
      column.reserve(n);
      for (const Sample& s : samples) column.push_back(s.*col.scalar);
      m.series[c].append_rows(column.data(), n);
    } else {
      std::vector<double> column;
      column.reserve(9 * n);
      for (const Sample& s : samples) column.insert(column.end(), (s.*col.tensor).begin(), (s.*col.tensor).end());
      m.series[c].append_rows(column.data(), n);
    }
  }
  m.n_samples += static_cast<std::int64_t>(n);
}

void RunFileWriter::write_snapshot(const Snapshot& snap) {
  Impl& m = impl();
  const std::string name = snapshot_name(snap.step);
  const std::size_t n = static_cast<std::size_t>(m.n_particles);
  if (snap.n_particles != m.n_particles)
    throw std::invalid_argument("snapshot of step " + std::to_string(snap.step) + " has " +
                                std::to_string(snap.n_particles) + " particles, the run has " +
                                std::to_string(m.n_particles));
  for (const auto& [field, member] : snapshot_vectors)
    if ((snap.*member).size() != 3 * n)
      throw std::invalid_argument("snapshot " + std::string(field) + " has " + std::to_string((snap.*member).size()) +
                                  " values, expected 3 x " + std::to_string(n));
  for (const auto& [field, member] : snapshot_scalars)
    if ((snap.*member).size() != n)
      throw std::invalid_argument("snapshot " + std::string(field) + " has " + std::to_string((snap.*member).size()) +
                                  " values, expected " + std::to_string(n));

  const h5::Group snapshots = m.file.open_group("snapshots");
  if (snapshots.has_link(name))
    throw std::runtime_error("snapshot /snapshots/" + name + " already exists in '" + m.path + "'");
  const h5::Group g = snapshots.create_group(name);
  g.write_attribute("step", snap.step);
  g.write_attribute("time", snap.time);
  g.write_attribute("strain", snap.strain);
  g.write_attribute("lees_edwards_offset", snap.lees_edwards_offset);
  for (const auto& [field, member] : snapshot_vectors)
    set_units(g.write_dataset(field, snap.*member, Shape{n, 3}), field);
  for (const auto& [field, member] : snapshot_scalars) set_units(g.write_dataset(field, snap.*member, Shape{n}), field);
  for (const auto& [field, member] : snapshot_tensors)
    set_units(g.write_dataset(field, (snap.*member).data(), tensor_shape), field);
  m.file.flush();
  m.xdmf.snapshots.push_back(xdmf_snapshot_of(g));
  m.snapshot_added();
}

void RunFileWriter::keep_xdmf_sidecar() {
  Impl& m = impl();
  m.xdmf_path = xdmf_sidecar_path(m.path);
  m.xdmf.h5_name = std::filesystem::path(m.path).filename().string();
  m.write_xdmf();
}

const std::string& RunFileWriter::xdmf_sidecar() const { return impl().xdmf_path; }

void RunFileWriter::append_structure(std::int64_t step, double strain, const StructureSample& sample) {
  Impl& m = impl();
  m.structure.append(m.file, step, strain, sample);
}

void RunFileWriter::write_results(const Results& r) {
  Impl& m = impl();
  if (m.file.has_link("results")) m.file.delete_link("results");
  const h5::Group g = m.file.create_group("results");
  for (const auto& [name, member] : result_estimates) {
    g.write_attribute(name, (r.*member).value);
    g.write_attribute(std::string(name) + "_stderr", (r.*member).stderr_);
  }
  for (const auto& [name, member] : result_estimates) g.write_attribute(std::string(name) + "_drift", (r.*member).drift);
  g.write_attribute("averaging_start_strain", r.averaging_start_strain);
  g.write_attribute("n_samples_averaged", r.n_samples_averaged);
  g.write_attribute("max_abs_drift", r.max_abs_drift);
  g.write_attribute("max_drift_quantity", r.max_drift_quantity);
  for (const auto& [name, member] : result_structure) g.write_attribute(name, r.*member);
  g.write_attribute("n_structure_averaged", r.n_structure_averaged);
  g.write_attribute("arrangement", r.arrangement);
  for (const auto& [name, member] : result_tensors)
    set_units(g.write_dataset(name, (r.*member).data(), tensor_shape), name);
}

void RunFileWriter::set_status(const std::string& status) {
  Impl& m = impl();
  if (!is_valid_status(status))
    throw std::invalid_argument("run status '" + status + "' is not \"running\", \"complete\" or \"failed: <reason>\"");
  m.file.write_attribute("status", status);
  if (status != "running") m.file.write_attribute("finished_utc", utc_now());
  m.file.flush();
  m.write_xdmf_if_pending();
}

void RunFileWriter::flush() {
  Impl& m = impl();
  m.file.flush();
  m.write_xdmf_if_pending();
}

const std::string& RunFileWriter::path() const { return impl().path; }

void RunFileWriter::renamed_to(const std::string& path) { impl().path = path; }

std::int64_t RunFileWriter::n_samples() const { return impl().n_samples; }

std::int64_t RunFileWriter::n_structure() const { return impl().structure.rows; }

// ---- Readers ------------------------------------------------------------------------------------------

namespace {

std::map<std::string, double> read_all_attributes(const std::string& path, const std::string& group) {
  const h5::Group g = h5::File::open(path).open_group(group);
  std::map<std::string, double> values;
  for (const std::string& name : g.attribute_names())
    if (g.attribute_type(name).cls != h5::TypeInfo::String) values[name] = g.read_attribute_double(name);
  return values;
}

Tensor read_tensor(const h5::Group& g, const std::string& name) {
  const h5::Dataset d = g.open_dataset(name);
  const std::vector<double> v = d.read_doubles();
  if (d.shape() != tensor_shape)
    throw std::runtime_error("'" + d.path() + "' has shape " + h5::describe(d.shape()) + ", expected (3, 3)");
  Tensor t;
  std::copy(v.begin(), v.end(), t.begin());
  return t;
}

}  // namespace

std::string read_status(const std::string& path) { return h5::File::open(path).read_attribute_string("status"); }

RunFileIdentity read_run_identity(const std::string& path) {
  const h5::File f = h5::File::open(path);
  return RunFileIdentity{f.read_attribute_string("status"), f.read_attribute_string("input_toml"),
                         f.read_attribute_string("created_utc")};
}

std::map<std::string, double> read_parameters(const std::string& path) {
  return read_all_attributes(path, "parameters");
}

std::map<std::string, double> read_dimensionless(const std::string& path) {
  return read_all_attributes(path, "dimensionless");
}

PackingOutcome read_packing(const std::string& path) {
  const h5::Group g = h5::File::open(path).open_group("packing");
  PackingOutcome p;
  p.steps = g.read_attribute_int64("steps");
  p.converged = g.read_attribute_int64("converged") != 0;
  p.max_grad_gamma = g.read_attribute_double("max_grad_gamma");
  p.max_speed = g.read_attribute_double("max_speed");
  p.mean_gamma = g.read_attribute_double("mean_gamma");
  p.resting_pressure = g.read_attribute_double("resting_pressure");
  p.resting_density_mean = g.read_attribute_double("resting_density_mean");
  return p;
}

std::vector<Sample> read_timeseries(const std::string& path) {
  const h5::Group ts = h5::File::open(path).open_group("timeseries");
  std::vector<Sample> samples;
  bool first = true;
  for (const SeriesColumn& col : series_columns) {
    if (optional_column(col) && !ts.has_link(col.name)) continue;  // stays 0 (first is set by step)
    const h5::Dataset d = ts.open_dataset(col.name);
    const Shape shape = d.shape();
    if (shape.empty()) throw std::runtime_error("'" + d.path() + "' is scalar, expected one row per sample");
    if (first) {
      samples.resize(shape[0]);
      first = false;
    } else if (shape[0] != samples.size()) {
      throw std::runtime_error("'" + d.path() + "' has " + std::to_string(shape[0]) + " rows, /timeseries/step has " +
                               std::to_string(samples.size()));
    }
    if (col.integer != nullptr) {
      const std::vector<std::int64_t> v = d.read_int64s();
      for (std::size_t i = 0; i < samples.size(); ++i) samples[i].*col.integer = v[i];
    } else if (col.scalar != nullptr) {
      const std::vector<double> v = d.read_doubles();
      if (v.size() != samples.size()) throw std::runtime_error("'" + d.path() + "' is not one value per sample");
      for (std::size_t i = 0; i < samples.size(); ++i) samples[i].*col.scalar = v[i];
    } else {
      const std::vector<double> v = d.read_doubles();
      if (v.size() != 9 * samples.size()) throw std::runtime_error("'" + d.path() + "' is not 3 x 3 per sample");
      for (std::size_t i = 0; i < samples.size(); ++i)
        std::copy(v.begin() + 9 * i, v.begin() + 9 * (i + 1), (samples[i].*col.tensor).begin());
    }
  }
  return samples;
}

std::vector<std::int64_t> read_snapshot_steps(const std::string& path) {
  const h5::Group g = h5::File::open(path).open_group("snapshots");
  std::vector<std::int64_t> steps;
  // Zero-padded names sort by step, and link_names() is in name order.
  for (const std::string& name : g.link_names()) steps.push_back(g.open_group(name).read_attribute_int64("step"));
  return steps;
}

Snapshot read_snapshot(const std::string& path, std::int64_t step) {
  const h5::File file = h5::File::open(path);
  const h5::Group g = file.open_group("snapshots/" + snapshot_name(step));
  Snapshot s;
  s.step = g.read_attribute_int64("step");
  s.time = g.read_attribute_double("time");
  s.strain = g.read_attribute_double("strain");
  s.lees_edwards_offset = g.read_attribute_double("lees_edwards_offset");
  for (const auto& [name, member] : snapshot_vectors) s.*member = g.open_dataset(name).read_doubles();
  for (const auto& [name, member] : snapshot_scalars) s.*member = g.open_dataset(name).read_doubles();
  for (const auto& [name, member] : snapshot_tensors) s.*member = read_tensor(g, name);
  s.n_particles = static_cast<std::int64_t>(s.density.size());
  return s;
}

Results read_results(const std::string& path) {
  const h5::Group g = h5::File::open(path).open_group("results");
  Results r;
  for (const auto& [name, member] : result_estimates) {
    (r.*member).value = g.read_attribute_double(name);
    (r.*member).stderr_ = g.read_attribute_double(std::string(name) + "_stderr");
    // Files written before the drift was measured lack it: NaN (not measured).
    const std::string drift = std::string(name) + "_drift";
    if (g.has_attribute(drift)) (r.*member).drift = g.read_attribute_double(drift);
  }
  r.averaging_start_strain = g.read_attribute_double("averaging_start_strain");
  r.n_samples_averaged = g.read_attribute_int64("n_samples_averaged");
  if (g.has_attribute("max_abs_drift")) r.max_abs_drift = g.read_attribute_double("max_abs_drift");
  if (g.has_attribute("max_drift_quantity")) r.max_drift_quantity = g.read_attribute_string("max_drift_quantity");
  for (const auto& [name, member] : result_structure)
    if (g.has_attribute(name)) r.*member = g.read_attribute_double(name);
  if (g.has_attribute("n_structure_averaged")) r.n_structure_averaged = g.read_attribute_int64("n_structure_averaged");
  if (g.has_attribute("arrangement")) r.arrangement = g.read_attribute_string("arrangement");
  for (const auto& [name, member] : result_tensors) r.*member = read_tensor(g, name);
  return r;
}

StructureSeries read_structure(const std::string& path) {
  const h5::File file = h5::File::open(path);
  StructureSeries out;
  if (!file.has_link("structure")) return out;
  const h5::Group g = file.open_group("structure");
  out.bins = static_cast<int>(g.read_attribute_int64("bins"));
  out.r_max = g.read_attribute_double("r_max");
  out.q6_cutoff = g.read_attribute_double("q6_cutoff");
  out.step = g.open_dataset("step").read_int64s();
  out.layer_count = g.open_dataset("layer_count").read_int64s();
  out.strain = g.open_dataset("strain").read_doubles();
  out.q6_mean = g.open_dataset("q6_mean").read_doubles();
  out.Q6_global = g.open_dataset("Q6_global").read_doubles();
  out.coordination = g.open_dataset("coordination").read_doubles();
  out.layer_order = g.open_dataset("layer_order").read_doubles();
  out.g_r = g.open_dataset("g_r").read_doubles();
  const std::size_t n = out.step.size();
  for (const std::size_t m : {out.layer_count.size(), out.strain.size(), out.q6_mean.size(), out.Q6_global.size(),
                              out.coordination.size(), out.layer_order.size()})
    if (m != n) throw std::runtime_error("'" + path + "': the /structure datasets differ in length");
  if (out.g_r.size() != n * static_cast<std::size_t>(out.bins))
    throw std::runtime_error("'" + path + "': /structure/g_r is not bins values per sample");
  return out;
}

void write_structure_series(const std::string& path, const std::vector<std::pair<std::int64_t, double>>& step_strain,
                            const std::vector<StructureSample>& samples) {
  if (step_strain.size() != samples.size())
    throw std::invalid_argument("write_structure_series: one (step, strain) per sample");
  h5::File file = h5::File::open(path, true);
  if (file.has_link("structure")) throw std::runtime_error("'" + path + "' already has /structure");
  StructureWriter w;
  for (std::size_t k = 0; k < samples.size(); ++k) w.append(file, step_strain[k].first, step_strain[k].second, samples[k]);
  file.flush();
}

// ---- Validation ---------------------------------------------------------------------------------------

namespace {

const char* kind_name(Kind kind) {
  switch (kind) {
    case Kind::Float64: return "float64";
    case Kind::Int64: return "int64";
    default: return "string";
  }
}

bool matches(const h5::TypeInfo& t, Kind kind) {
  switch (kind) {
    case Kind::Float64: return t.cls == h5::TypeInfo::Float && t.size == 8;
    case Kind::Int64: return t.cls == h5::TypeInfo::Integer && t.size == 8 && t.is_signed;
    default: return t.cls == h5::TypeInfo::String;
  }
}

std::string join(const std::string& parent, const std::string& name) {
  return parent == "/" ? "/" + name : parent + "/" + name;
}

// "attribute 'status' of /" for messages.
std::string attr_where(const std::string& obj_path, const std::string& name) {
  return "attribute '" + name + "' of " + obj_path;
}

// Collects problems; each check reports what is wrong and returns whether the object is usable.
class Validator {
 public:
  bool running = false;  // the file's status is "running" (a run goes on, or one was killed)
  std::vector<std::string> problems;

  void problem(std::string text) { problems.push_back(std::move(text)); }

  // A group below `parent`, or nothing (reported) if it is missing or not a group.
  bool group(const h5::Group& parent, const std::string& parent_path, const std::string& name, h5::Group& out) {
    const std::string path = join(parent_path, name);
    if (!parent.has_link(name)) {
      problem("missing group " + path);
      return false;
    }
    if (!parent.is_group(name)) {
      problem(path + " is not a group");
      return false;
    }
    out = parent.open_group(name);
    return true;
  }

  bool attribute(const h5::Object& obj, const std::string& obj_path, const AttrSpec& spec) {
    const std::string where = attr_where(obj_path, spec.name);
    if (!obj.has_attribute(spec.name)) {
      problem("missing " + where);
      return false;
    }
    const h5::TypeInfo type = obj.attribute_type(spec.name);
    const Shape shape = obj.attribute_shape(spec.name);
    if (!matches(type, spec.kind) || !shape.empty()) {
      problem(where + " is " + h5::describe(type) + " " + h5::describe(shape) + ", expected " + kind_name(spec.kind) +
              " scalar");
      return false;
    }
    // The value itself must be readable (a file cut short by a crash can hold the header but not the data).
    try {
      if (spec.kind == Kind::Float64) (void)obj.read_attribute_double(spec.name);
      else if (spec.kind == Kind::Int64) (void)obj.read_attribute_int64(spec.name);
      else (void)obj.read_attribute_string(spec.name);
    } catch (const std::exception& e) {
      problem(where + " cannot be read: " + e.what());
      return false;
    }
    return true;
  }

  // `expected` with a dimension of `unknown` accepts any extent there.
  static constexpr hsize_t unknown = ~hsize_t{0};

  // `note` says where an expected extent comes from, for the shape message.
  bool dataset(const h5::Group& parent, const std::string& parent_path, const std::string& name, Kind kind,
               const Shape& expected, const std::string& note = "", h5::Dataset* out = nullptr) {
    const std::string path = join(parent_path, name);
    if (!parent.has_link(name)) {
      problem("missing dataset " + path);
      return false;
    }
    if (!parent.is_dataset(name)) {
      problem(path + " is not a dataset");
      return false;
    }
    h5::Dataset d = parent.open_dataset(name);
    const h5::TypeInfo type = d.type();
    const Shape shape = d.shape();
    bool ok = matches(type, kind);
    if (!ok) problem("dataset " + path + " is " + h5::describe(type) + ", expected " + kind_name(kind));
    bool shape_ok = shape.size() == expected.size();
    for (std::size_t i = 0; shape_ok && i < shape.size(); ++i)
      shape_ok = expected[i] == unknown || expected[i] == shape[i];
    if (!shape_ok) {
      problem("dataset " + path + " has shape " + h5::describe(shape) + ", expected " + describe_expected(expected) +
              note);
      ok = false;
    }
    // Every element is read: it must be readable, and a float64 one finite (a run stops before it would
    // write a NaN or Inf state, so one in the file means damage).
    if (ok) {
      try {
        if (kind == Kind::Float64) {
          const std::vector<double> values = d.read_doubles();
          for (std::size_t i = 0; i < values.size(); ++i)
            if (!std::isfinite(values[i])) {
              problem("dataset " + path + " holds a non-finite value (" + std::to_string(values[i]) +
                      ") at element " + std::to_string(i));
              ok = false;
              break;
            }
        } else if (kind == Kind::Int64) {
          (void)d.read_int64s();
        }
      } catch (const std::exception& e) {
        problem("dataset " + path + " cannot be read: " + e.what());
        ok = false;
      }
    }
    if (ok && out != nullptr) *out = std::move(d);
    return ok;
  }

  static std::string describe_expected(const Shape& shape) {
    std::string text = "(";
    for (std::size_t i = 0; i < shape.size(); ++i)
      text += (i > 0 ? ", " : "") + (shape[i] == unknown ? std::string("any") : std::to_string(shape[i]));
    return text + ")";
  }

  void check_file(const h5::File& file, bool require_complete);

 private:
  void check_timeseries(const h5::Group& ts);
  std::size_t check_snapshots(const h5::Group& snaps, hsize_t n_particles);
  void check_results(const h5::Group& results);
  void check_structure(const h5::Group& structure);
};

void Validator::check_structure(const h5::Group& g) {
  for (const AttrSpec& spec : {AttrSpec{"r_max", Kind::Float64}, AttrSpec{"bins", Kind::Int64},
                               AttrSpec{"q6_cutoff", Kind::Float64}})
    attribute(g, "/structure", spec);
  hsize_t n = unknown;
  if (g.is_dataset("step")) {
    const Shape shape = g.open_dataset("step").shape();
    if (shape.size() == 1) n = shape[0];
  }
  const hsize_t bins = g.has_attribute("bins") ? static_cast<hsize_t>(std::max<std::int64_t>(0, g.read_attribute_int64("bins")))
                                               : unknown;
  const std::string note = " (rows from /structure/step)";
  for (const char* c : structure_int_columns) dataset(g, "/structure", c, Kind::Int64, {n}, note);
  for (const char* c : structure_double_columns) dataset(g, "/structure", c, Kind::Float64, {n}, note);
  dataset(g, "/structure", "g_r", Kind::Float64, {n, bins}, note + ", bins from its attribute");
}

void Validator::check_file(const h5::File& file, bool require_complete) {
  // Root attributes, with the values of schema and status.
  std::string status;
  for (const AttrSpec& spec : root_attrs) {
    if (!attribute(file, "/", spec)) continue;
    const std::string value = file.read_attribute_string(spec.name);
    if (std::string(spec.name) == "schema" && value != run_file_schema)
      problem(attr_where("/", "schema") + " is \"" + value + "\", expected \"" + run_file_schema + "\"");
    if (std::string(spec.name) == "status") {
      status = value;
      if (!is_valid_status(value))
        problem(attr_where("/", "status") + " is \"" + value + "\", expected \"running\", \"complete\" or \"failed: <reason>\"");
    }
  }
  if (require_complete && is_valid_status(status) && status != "complete") problem("status is \"" + status + "\", expected \"complete\"");
  const bool complete = status == "complete";
  running = status == "running";

  // Parameters; n_particles sizes the snapshots.
  hsize_t n_particles = unknown;
  h5::Group g;
  if (group(file, "/", "parameters", g)) {
    bool have_n = true, have_side = true;
    for (const AttrSpec& spec : parameter_attrs) {
      const bool ok = attribute(g, "/parameters", spec);
      if (std::string(spec.name) == "n_particles") have_n = ok;
      if (std::string(spec.name) == "n_per_side") have_side = ok;
    }
    if (have_n) {
      const std::int64_t n = g.read_attribute_int64("n_particles");
      if (n <= 0) problem(attr_where("/parameters", "n_particles") + " is " + std::to_string(n) + ", expected > 0");
      else n_particles = static_cast<hsize_t>(n);
      if (have_side) {
        const std::int64_t side = g.read_attribute_int64("n_per_side");
        if (side * side * side != n)
          problem(attr_where("/parameters", "n_particles") + " is " + std::to_string(n) + ", expected n_per_side^3 = " +
                  std::to_string(side * side * side));
      }
    }
  }
  if (group(file, "/", "dimensionless", g))
    for (const AttrSpec& spec : dimensionless_attrs) attribute(g, "/dimensionless", spec);
  if (group(file, "/", "packing", g))
    for (const AttrSpec& spec : packing_attrs) attribute(g, "/packing", spec);
  if (group(file, "/", "timeseries", g)) check_timeseries(g);

  std::size_t n_snapshots = 0;
  if (group(file, "/", "snapshots", g)) n_snapshots = check_snapshots(g, n_particles);
  if (complete && n_snapshots == 0) problem("status is \"complete\" but /snapshots holds no snapshot");

  if (file.has_link("structure") && group(file, "/", "structure", g)) check_structure(g);
  if (file.has_link("results")) {
    if (group(file, "/", "results", g)) check_results(g);
  } else if (complete) {
    problem("missing group /results (status is \"complete\")");
  }
}

void Validator::check_timeseries(const h5::Group& ts) {
  // The common length n: from step if it is a 1-D dataset, else from the first dataset there is.
  hsize_t n = unknown;
  std::string n_from;
  for (const char* name : {"step", "time", "strain", "density_mean"}) {
    if (ts.is_dataset(name)) {
      const Shape shape = ts.open_dataset(name).shape();
      if (shape.size() == 1) {
        n = shape[0];
        n_from = name;
        break;
      }
    }
  }
  for (const SeriesColumn& col : series_columns) {
    if (optional_column(col) && !ts.has_link(col.name)) continue;
    const Kind kind = col.integer != nullptr ? Kind::Int64 : Kind::Float64;
    const Shape expected = col.tensor != nullptr ? Shape{n, 3, 3} : Shape{n};
    h5::Dataset d;
    const std::string note = n_from.empty() ? "" : " (n_samples from /timeseries/" + n_from + ")";
    if (!dataset(ts, "/timeseries", col.name, kind, expected, note, &d) || col.integer == nullptr || n == unknown)
      continue;
    const std::vector<std::int64_t> values = d.read_int64s();
    if (std::string(col.name) == "step") {
      for (std::size_t i = 1; i < values.size(); ++i)
        if (values[i] <= values[i - 1]) {
          // The rows a kill left unwritten at the end of a running run's series read as the fill value 0
          // (docs/hdf5-schema.md, "Files of a running run"); --resume drops them with every row after its
          // checkpoint.
          const bool torn_tail = running && std::all_of(values.begin() + static_cast<std::ptrdiff_t>(i),
                                                        values.end(), [](std::int64_t v) { return v == 0; });
          if (!torn_tail)
            problem("dataset /timeseries/step is not strictly increasing (row " + std::to_string(i) + ": " +
                    std::to_string(values[i - 1]) + " then " + std::to_string(values[i]) + ")");
          break;
        }
    } else {
      for (std::size_t i = 0; i < values.size(); ++i)
        if (values[i] < 0) {
          problem("dataset /timeseries/" + std::string(col.name) + " holds " + std::to_string(values[i]) +
                  " at row " + std::to_string(i) + ", expected at least 0 (0: not recorded)");
          break;
        }
    }
  }
}

std::size_t Validator::check_snapshots(const h5::Group& snaps, hsize_t n_particles) {
  std::size_t count = 0;
  for (const std::string& name : snaps.link_names()) {
    const std::string path = "/snapshots/" + name;
    const bool digits = name.size() == 10 && name.find_first_not_of("0123456789") == std::string::npos;
    if (!digits) problem("snapshot name " + path + " is not a step of 10 digits");
    h5::Group g;
    if (!group(snaps, "/snapshots", name, g)) continue;
    ++count;
    for (const AttrSpec& spec : snapshot_attrs) {
      if (attribute(g, path, spec) && digits && std::string(spec.name) == "step") {
        const std::int64_t step = g.read_attribute_int64("step");
        if (step < 0 || step > 9999999999LL || snapshot_name(step) != name)
          problem(attr_where(path, "step") + " is " + std::to_string(step) + ", which does not match the name");
      }
    }
    const std::string note = " (N from /parameters n_particles)";
    for (const auto& entry : snapshot_vectors) dataset(g, path, entry.first, Kind::Float64, {n_particles, 3}, note);
    for (const auto& entry : snapshot_scalars) dataset(g, path, entry.first, Kind::Float64, {n_particles}, note);
    for (const auto& entry : snapshot_tensors) dataset(g, path, entry.first, Kind::Float64, tensor_shape);
  }
  return count;
}

void Validator::check_results(const h5::Group& results) {
  for (const auto& entry : result_estimates) {
    const std::string name = entry.first;
    const std::string err = name + "_stderr";
    attribute(results, "/results", {name.c_str(), Kind::Float64});
    attribute(results, "/results", {err.c_str(), Kind::Float64});
  }
  attribute(results, "/results", {"averaging_start_strain", Kind::Float64});
  attribute(results, "/results", {"n_samples_averaged", Kind::Int64});
  // Added later (stationarity): optional, but of the right type when present.
  for (const auto& entry : result_estimates) {
    const std::string drift = std::string(entry.first) + "_drift";
    if (results.has_attribute(drift)) attribute(results, "/results", {drift.c_str(), Kind::Float64});
  }
  if (results.has_attribute("max_abs_drift")) attribute(results, "/results", {"max_abs_drift", Kind::Float64});
  if (results.has_attribute("max_drift_quantity"))
    attribute(results, "/results", {"max_drift_quantity", Kind::String});
  for (const auto& entry : result_structure)
    if (results.has_attribute(entry.first)) attribute(results, "/results", {entry.first, Kind::Float64});
  if (results.has_attribute("n_structure_averaged"))
    attribute(results, "/results", {"n_structure_averaged", Kind::Int64});
  if (results.has_attribute("arrangement")) attribute(results, "/results", {"arrangement", Kind::String});
  for (const auto& entry : result_tensors) dataset(results, "/results", entry.first, Kind::Float64, tensor_shape);
}

}  // namespace

std::vector<std::string> validate_run_file(const std::string& path, bool require_complete) {
  Validator v;
  try {
    const h5::File file = h5::File::open(path);
    v.check_file(file, require_complete);
  } catch (const std::exception& e) {
    v.problem(e.what());
  }
  return v.problems;
}

std::vector<std::string> validate_run_file_isolated(const std::string& path, bool require_complete,
                                                    double timeout_seconds) {
  int fds[2];
  if (pipe(fds) != 0) return validate_run_file(path, require_complete);
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    return validate_run_file(path, require_complete);
  }
  if (pid == 0) {
    // The child: HDF5 only (no threads of the parent exist here), the problems down the pipe, then _exit.
    close(fds[0]);
    std::string text;
    for (const std::string& p : validate_run_file(path, require_complete)) text += p + '\n';
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = write(fds[1], text.data() + done, text.size() - done);
      if (n <= 0) break;
      done += static_cast<std::size_t>(n);
    }
    _exit(0);
  }
  close(fds[1]);
  std::string text;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_seconds);
  bool timed_out = false;
  for (;;) {
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = poll(&p, 1, static_cast<int>(std::min(left * 1000.0, 1000.0)) + 1);
    if (r < 0 && errno != EINTR) break;
    if (r <= 0) continue;
    char buf[4096];
    const ssize_t n = read(fds[0], buf, sizeof buf);
    if (n <= 0) break;  // end of file: the child is done
    text.append(buf, static_cast<std::size_t>(n));
  }
  close(fds[0]);
  if (timed_out) kill(pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out)
    return {"libhdf5 did not finish reading the file within " + std::to_string(static_cast<long>(timeout_seconds)) +
            " s (a damaged file: docs/fuzzing.md); the reading was stopped"};
  if (WIFSIGNALED(status))
    return {"reading the file crashed libhdf5 (signal " + std::to_string(WTERMSIG(status)) +
            "; a damaged file: docs/fuzzing.md)"};
  std::vector<std::string> problems;
  std::size_t start = 0, end;
  while ((end = text.find('\n', start)) != std::string::npos) {
    problems.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return problems;
}

}  // namespace sph

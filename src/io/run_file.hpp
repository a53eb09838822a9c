// The HDF5 run file: one per run, schema "sphshear-run/1" (docs/hdf5-schema.md). RunFileWriter creates it and
// grows it while the run goes on; the free functions read it back and check it against the schema.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "io/run_file_layout.hpp"
#include "io/run_record.hpp"
#include "io/structure_sample.hpp"

namespace sph {

// Writes one run file. Every method throws std::runtime_error (naming the object) when HDF5 fails and
// std::invalid_argument for records of the wrong size. Not thread-safe; use from one thread.
class RunFileWriter {
 public:
  // Creates `path` (replacing an existing file) and writes the root attributes (status "running"),
  // /parameters, /dimensionless, /packing, the empty extendible /timeseries datasets and an empty /snapshots.
  RunFileWriter(const std::string& path, const RunHeader& header);
  // Opens the run file of an interrupted run to continue it after `step`, the step of its checkpoint, which
  // recorded that the file then held `timeseries_rows` rows of /timeseries and `structure_rows` of /structure:
  // drops the rows, snapshots and /results of later steps (written after the checkpoint) and sets the status
  // back to "running". Throws std::runtime_error when the file cannot be read or written or holds fewer rows
  // up to `step` than the checkpoint recorded (it is not the file the checkpoint belongs to).
  static RunFileWriter continue_after(const std::string& path, std::int64_t step, std::int64_t timeseries_rows,
                                      std::int64_t structure_rows);
  ~RunFileWriter();  // closes the file; the status stays whatever was set last
  RunFileWriter(RunFileWriter&&) noexcept;
  RunFileWriter& operator=(RunFileWriter&&) noexcept;
  RunFileWriter(const RunFileWriter&) = delete;
  RunFileWriter& operator=(const RunFileWriter&) = delete;

  // Appends the samples, in order, as rows of every /timeseries dataset (no flush).
  void append_samples(const std::vector<Sample>& samples);
  // Writes /snapshots/<snapshot_name(step)>; its n_particles must be /parameters n_particles, the arrays
  // n_particles x 3 and n_particles long. A second snapshot of the same step is an error. Flushes.
  void write_snapshot(const Snapshot& snapshot);
  // Appends a row to /structure (created at the first call, with r_max, bins and q6_cutoff as attributes; every
  // later sample must have the same bins): step, strain, q6_mean, Q6_global, coordination, layer_order,
  // layer_count and g_r (bins per row). No flush.
  void append_structure(std::int64_t step, double strain, const StructureSample& sample);
  // Writes the XDMF sidecar of the file (xdmf.hpp) beside it now, named after its current path, and again after
  // later snapshots: at once for the first two, then at most every 30 s, and at every flush, status change and
  // close (so a killed run's sidecar lists the snapshots up to its last flush). Throws OutputError when a file
  // that sphshear did not write is in its place.
  void keep_xdmf_sidecar();
  // The sidecar's path, empty before keep_xdmf_sidecar().
  const std::string& xdmf_sidecar() const;
  // Writes (or replaces) /results.
  void write_results(const Results& results);
  // Rewrites the root attribute status: "running", "complete" or "failed: <reason>" (anything else is
  // std::invalid_argument). Flushes.
  void set_status(const std::string& status);
  // H5Fflush: everything written so far survives if the process dies afterwards.
  void flush();

  const std::string& path() const;
  // The file was renamed (by the caller, while open) to `path`: messages name it from now on.
  void renamed_to(const std::string& path);
  std::int64_t n_samples() const;  // rows of /timeseries so far
  std::int64_t n_structure() const;  // rows of /structure so far

 private:
  struct Impl;
  RunFileWriter() = default;
  Impl& impl() const;  // throws std::logic_error after a move
  std::unique_ptr<Impl> impl_;
};

// Checks the file against the schema: every group, attribute and dataset, its type (float64, int64, string)
// and shape (timeseries of one common length, tensors 3 x 3, snapshot arrays N x 3 / N with N from
// /parameters n_particles), the schema and status values. A file whose status is "complete" must also hold
// /results and at least one snapshot; with require_complete the status must be "complete". Returns the
// problems as readable lines, empty if the file is valid. Never throws (a file that cannot be opened is a
// problem).
std::vector<std::string> validate_run_file(const std::string& path, bool require_complete);
// validate_run_file in a child process (fork), for files that may be damaged: libhdf5 1.10 can crash or loop
// without end on some damaged files (docs/fuzzing.md), and then this returns a problem saying so instead
// of taking the caller with it. A child that has not finished after `timeout_seconds` is killed.
std::vector<std::string> validate_run_file_isolated(const std::string& path, bool require_complete,
                                                    double timeout_seconds = 60.0);

// Readers (throw std::runtime_error if the file or an object is missing).
std::string read_status(const std::string& path);
// The root attributes that say which run a file holds: its status, its input and when it was created.
struct RunFileIdentity {
  std::string status, input_toml, created_utc;
};
RunFileIdentity read_run_identity(const std::string& path);
// All numeric attributes of /parameters and /dimensionless by name, int64 values converted to double (string
// attributes such as packing_start are left out).
std::map<std::string, double> read_parameters(const std::string& path);
std::map<std::string, double> read_dimensionless(const std::string& path);
PackingOutcome read_packing(const std::string& path);
std::vector<Sample> read_timeseries(const std::string& path);
std::vector<std::int64_t> read_snapshot_steps(const std::string& path);  // ascending
Snapshot read_snapshot(const std::string& path, std::int64_t step);
Results read_results(const std::string& path);

// The rows of /structure (empty vectors if the file has none: files of runs without structure samples).
struct StructureSeries {
  std::vector<std::int64_t> step, layer_count;
  std::vector<double> strain, q6_mean, Q6_global, coordination, layer_order;
  std::vector<double> g_r;  // rows x bins, row-major
  int bins = 0;
  double r_max = 0.0, q6_cutoff = 0.0;
};
StructureSeries read_structure(const std::string& path);
// Adds /structure to an existing run file (opened for writing; std::runtime_error if it already has one).
void write_structure_series(const std::string& path, const std::vector<std::pair<std::int64_t, double>>& step_strain,
                            const std::vector<StructureSample>& samples);

}  // namespace sph

// The checkpoint files of a run (schema "sphshear-checkpoint/1", docs/hdf5-schema.md, "Checkpoint files"): the
// member state the run continues from (MemberState) and what ties it to its run file and input. Two
// generations live beside the run file, `<output.file>.checkpoint` (the newest) and `.checkpoint.prev` (the
// one before), so that the members of an ensemble killed between their checkpoints can continue from a step
// they all have. A new checkpoint is written whole as `.checkpoint.new`, flushed to disk, and renamed into
// place only then: a kill at any moment leaves every complete checkpoint readable.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "io/run_record.hpp"

namespace sph {

inline constexpr const char* checkpoint_schema = "sphshear-checkpoint/1";

// `<run_file>.checkpoint`, the newest checkpoint.
std::string checkpoint_path(const std::string& run_file);

struct CheckpointRecord {
  std::string input_toml;       // to_toml of the run's configuration
  std::string run_created_utc;  // created_utc of the run file it continues (which run file it belongs to)
  std::string code_version;
  std::string execution_space;  // where it was written ("OpenMP (2 threads)")
  std::string written_utc;
  std::int64_t timeseries_rows = 0;  // rows of the run file's /timeseries and /structure at the checkpoint
  std::int64_t structure_rows = 0;
  MemberState state;
};

// Writes a new checkpoint of the run in `run_file`: `.checkpoint.new`, fsync, then the newest becomes
// `.checkpoint.prev` and the new one `.checkpoint` (renames, then an fsync of the directory). Throws
// OutputError (file_safety.hpp) when it cannot. For tests of a kill during the write: with
// SPHSHEAR_TEST_KILL_IN_CHECKPOINT = N in the environment, the process kills itself (SIGKILL) in the Nth write
// of this process, with the new file half written.
void write_checkpoint(const std::string& run_file, const CheckpointRecord& record);

// Reads one checkpoint file of a run of `n_particles` particles. Throws std::runtime_error (naming the file and
// what is wrong) when it cannot be read, has another schema, or its arrays are not n_particles x 3.
CheckpointRecord read_checkpoint(const std::string& path, std::int64_t n_particles);

// Every checkpoint of the run in `run_file` that can be read (the two generations, and a complete new one a
// kill left before its rename), newest step first, one per step. The files that cannot be read are listed in
// `problems` when given.
std::vector<CheckpointRecord> read_checkpoints(const std::string& run_file, std::int64_t n_particles,
                                               std::vector<std::string>* problems = nullptr);

// Removes the checkpoint files of the run in `run_file` (a complete run, or a run started again).
void remove_checkpoints(const std::string& run_file);

}  // namespace sph

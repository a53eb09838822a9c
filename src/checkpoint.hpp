// The checkpoint file of a run (schema "sphshear-checkpoint/1", docs/hdf5-schema.md, "Checkpoint file"): the
// member state the run continues from (MemberState) and what ties it to its run file and input. It lives
// beside the run file as `<output.file>.checkpoint` and is replaced whole: written as `.checkpoint.new`,
// flushed to disk and renamed over the previous one, which stays until the new one is complete.
#pragma once

#include <cstdint>
#include <string>

#include "run_record.hpp"

namespace sph {

inline constexpr const char* checkpoint_schema = "sphshear-checkpoint/1";

// `<run_file>.checkpoint`.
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

// Writes `path` atomically (path + ".new", fsync, rename). Throws OutputError (file_safety.hpp) when it
// cannot. For tests of a kill during the write: with SPHSHEAR_TEST_KILL_IN_CHECKPOINT = N in the
// environment, the process kills itself (SIGKILL) in the Nth write of this process, with the new file half
// written.
void write_checkpoint(const std::string& path, const CheckpointRecord& record);

// Reads a checkpoint of a run of `n_particles` particles. Throws std::runtime_error (naming the file and what
// is wrong) when it cannot be read, has another schema, or its arrays are not n_particles x 3.
CheckpointRecord read_checkpoint(const std::string& path, std::int64_t n_particles);

}  // namespace sph

// The engines of a sweep: its jobs (study/sweep_job.hpp) run in child processes of the sphshear binary. The
// ensemble engine (the default) runs the pending members of each compatible group (the same n_per_side,
// h_over_s, neighbour skin and pair list) as one `sphshear ensemble` process on all cores; the process engine
// runs one `sphshear run` per member, several at once. The driver (study/sweep.hpp, run_sweep) starts them,
// reads their progress and collects their results.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>
#include <vector>

#include "study/sweep_job.hpp"

namespace sph {

// The environment of the sweep's children: the sweep's own, with OMP_PROC_BIND=false, and GOMP_SPINCOUNT=1000
// (kShortSpinCount, openmp_wait.hpp) where short_spin_waits_apply() (docs/sweep.md).
std::vector<std::string> child_environment();

}  // namespace sph

namespace sph::sweep_detail {

// A child process of the sphshear binary: `run` of one member (process engine) or `ensemble` of several.
struct Child {
  std::vector<std::size_t> jobs;  // indices into the sweep's jobs; member k of an ensemble is jobs[k]
  pid_t pid = -1;
  int err_fd = -1;
  std::string err_buffer, last_lines;
  bool running = false;
};

// The children for the pending jobs (status 0), in job order: with `ensemble` one per group of compatible
// members (the ensemble engine), otherwise one per job (the process engine).
std::vector<Child> plan_children(const std::vector<Job>& jobs, bool ensemble);

// Starts `child` with `threads` Kokkos threads and the arguments `extra` appended; its jobs become running
// (status 1). Its stderr comes through the pipe child.err_fd, its stdout is discarded.
void start_child(Child& child, std::vector<Job>& jobs, const std::string& exe, int threads,
                 const std::vector<std::string>& extra);

// Reads what a child wrote to stderr: progress (steps done), members of an ensemble that finished (returned,
// as indices into child.jobs), and the last lines for messages.
std::vector<int> drain(Child& child, std::vector<Job>& jobs);

}  // namespace sph::sweep_detail

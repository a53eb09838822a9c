// The sweep file (schema sphshear-sweep/1, docs/sweep.md): the plan's classes and members with the status and
// normalised results of their runs, rewritten whole as the jobs (study/sweep_job.hpp) end; and the reuse of
// the run files of an earlier start.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "study/sweep_job.hpp"
#include "study/sweep_plan.hpp"

namespace sph::sweep_detail {

// Writes the sweep file at `path` whole to a temporary file and renames it over the old one, so it is never
// half written; `similarity` holds the similarity checks' deviations (member index, deviation).
void write_sweep_file(const std::string& path, const SweepSpec& spec, const SweepPlan& plan,
                      const std::vector<Job>& jobs, const std::vector<std::pair<int, double>>& similarity = {});

// A run file is reused when it is complete and was made from the same input. The output file name is left
// out of the comparison (it holds the output directory as typed, which may differ between starts).
bool complete_and_matching(const Job& job);

}  // namespace sph::sweep_detail

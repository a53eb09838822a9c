// One run of a sweep (study/sweep.hpp): a class representative with one seed, or a similarity check, with its
// input and run file and how far it got. Shared by the driver (sweep.cpp), the engines that run the jobs in
// child processes (sweep_engine.hpp) and the sweep file (sweep_file.hpp).
#pragma once

#include <cstdint>
#include <string>

#include "io/config.hpp"
#include "io/run_record.hpp"

namespace sph::sweep_detail {

struct Job {
  int member = 0;          // index into plan.members
  bool check = false;      // a similarity check (not the class representative)
  int seed_index = 0;      // 0 .. plan.seeds - 1: packing.seed = base seed + seed_index
  std::string toml_path, run_path;
  Config config;
  std::int64_t steps_done = 0;  // while running
  // 0 pending, 1 running, 2 complete, 3 failed, 4 reused (complete from an earlier start), 5 outside the tier
  // and never run, 6 run by another rank (on ranks other than 0)
  int status = 0;
  std::string message;
  Results results;
};

}  // namespace sph::sweep_detail

// How the threads of the OpenMP backend wait. libgomp (GCC's OpenMP runtime) lets a thread that waits for work
// or at a barrier spin GOMP_SPINCOUNT times (300 000 by default) before it sleeps. When any other work shares
// the cores, those spinning threads take the time slices that the thread being waited for needs: on 2 cores
// with one other busy process, the default 1000-particle run took 40.7 s instead of 2 s. With 1000 spins it
// took 3.7 s, and alone it ran at most 3 % slower than with the default, within the noise
// (docs/performance.md, "Other work on the same cores").
#pragma once

#include <string>

namespace sph {

// The spin count that sphshear's programs and the sweep's children run with, unless the environment chooses
// (OMP_WAIT_POLICY or GOMP_SPINCOUNT set).
inline constexpr int kShortSpinCount = 1000;

// True where the build's OpenMP runtime is libgomp and the environment sets neither OMP_WAIT_POLICY nor
// GOMP_SPINCOUNT, i.e. where restart_with_short_spin_waits would restart the program.
bool short_spin_waits_apply();

// libgomp reads GOMP_SPINCOUNT only when it is loaded, before main(). So where short_spin_waits_apply(), this
// sets GOMP_SPINCOUNT=kShortSpinCount and executes the program again with the same arguments (the same
// process: its PID and open files are kept; signal handlers are reset, so none may be installed yet). Call it
// first in main(), before any thread starts. It returns where nothing applies, and when the program cannot be
// executed again (the run then waits as libgomp's default does).
void restart_with_short_spin_waits(char** argv);

// How the OpenMP threads of this process wait, for `sphshear info` and the benchmarks' headers, e.g.
// "GOMP_SPINCOUNT=1000", "OMP_WAIT_POLICY=passive", "libgomp default (300 000 spins)", "no OpenMP backend".
std::string openmp_wait_description();

}  // namespace sph

// The engine's options (Ensemble, Simulation, RunOptions::engine): settings of speed, without Kokkos, so
// that the run driver's declarations stay free of it.
#pragma once

namespace sph {

// Whether the pair lists keep each entry's pair vector for the force launch (kernels/cell_list.hpp,
// NeighborList::geometry), which saves the force pair its gathers, minimum image and square root but costs
// 40 bytes per pair of memory traffic. Keep and Recompute give the same bits. Auto keeps it on host backends
// while the pair lists' geometry fits in kGeometryBytesPerThread per thread, and never on GPUs. Measured
// on 2 CPU cores (the git history of docs/performance.md): keeping it is faster up to about 8000 rows of
// 44 entries per thread (14 MB: ensembles of 8 members of N = 1000 on one thread, 16 on two), recomputing
// beyond (1.17x for 16 members on one thread, 2x for N = 125 000).
enum class PairGeometry { Auto, Keep, Recompute };

// How the engine runs its steps: settings of speed that leave the results' bits as they are (row blocks: the
// bits are then those of that many blocks on any thread count), chosen by the program that builds the engine
// (sphshear reads them from the environment: src/app/engine_environment.hpp, docs/input.md).
struct EngineOptions {
  PairGeometry pair_geometry = PairGeometry::Auto;  // whether the pair lists keep the pair geometry
  int row_blocks = 0;      // row blocks of each member's half lists (0: automatic; set_row_blocks)
  bool one_launch = true;  // host backends: the whole step in one launch where it applies (set_one_launch)
  int check_every = 16;    // device-resident steps between two looks of the host (set_check_every)
};

}  // namespace sph

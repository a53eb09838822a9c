// The ranks of a sweep started by an MPI launcher (`mpirun -np R sphshear sweep FILE`, docs/sweep.md). Every
// rank plans the same sweep; rank 0 owns the sweep file and the output directory's lock, decides which runs
// are pending and shares them out; each rank runs its share in its own child processes (the ensemble engine on
// its own device) and tells rank 0 when a run of its share ends. Without MPI in the build, or in a process
// no launcher started, there is one rank and nothing is sent.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sph {

// Whether this build has MPI (SPHSHEAR_ENABLE_MPI).
bool sweep_mpi_available();
// The number of processes an MPI launcher started with this one, from the environment it sets (Open MPI's
// OMPI_COMM_WORLD_SIZE, PMI_SIZE of MPICH/Hydra and Slurm's PMI); 0 when none did. Read in any build.
int launcher_world_size();
// Whether an MPI launcher started this process and the build has MPI.
bool started_by_mpi_launcher();

// MPI for the life of the object: initialised when the build has MPI and a launcher started the process
// (before Kokkos, so that Kokkos can see the rank), finalised at the end; nothing otherwise.
class MpiEnvironment {
 public:
  MpiEnvironment();
  ~MpiEnvironment();
  MpiEnvironment(const MpiEnvironment&) = delete;
  MpiEnvironment& operator=(const MpiEnvironment&) = delete;
  static bool active();  // initialised by an object that is alive
};

// A message from a rank to rank 0.
struct SweepMessage {
  enum Kind { Ended = 1, Finished = 2, Progress = 3 };
  int from = 0;
  Kind kind = Ended;
  std::int64_t job = 0, status = 0, steps = 0;  // Ended: job index and status; Progress: steps in flight
  std::string text;                             // Ended: the failure message
};

class SweepComm {
 public:
  // The one rank of this process.
  SweepComm() = default;
  // All ranks of MPI_COMM_WORLD when MpiEnvironment is active, else the one rank of this process.
  static SweepComm world();
  int rank() const { return rank_; }
  int size() const { return size_; }
  int local_rank() const { return local_rank_; }  // among the ranks of this node
  int local_size() const { return local_size_; }
  bool root() const { return rank_ == 0; }

  // Rank 0's values on every rank (the same length on every rank).
  void broadcast(std::vector<std::int64_t>& values) const;
  // To rank 0 (from another rank).
  void send(const SweepMessage& m) const;
  // On rank 0: the next message that has arrived, without waiting; false when there is none.
  bool receive(SweepMessage& m) const;
  // The largest value over the ranks, on every rank.
  std::int64_t max(std::int64_t value) const;
  void barrier() const;

 private:
  int rank_ = 0, size_ = 1, local_rank_ = 0, local_size_ = 1;
};

// The pending jobs' ranks: the longest first, each to the rank with the least work so far (the lowest rank
// on a tie). `cost` holds each pending job's steps; returns a rank per entry.
std::vector<int> share_out(const std::vector<std::int64_t>& cost, int ranks);

}  // namespace sph

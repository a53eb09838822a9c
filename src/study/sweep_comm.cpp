#include "study/sweep_comm.hpp"

#include <algorithm>
#include <cstdlib>
#include <numeric>
#include <sstream>
#include <stdexcept>

#ifdef SPHSHEAR_HAS_MPI
#include <mpi.h>
#endif

namespace sph {

namespace {
bool g_mpi_active = false;
}

bool sweep_mpi_available() {
#ifdef SPHSHEAR_HAS_MPI
  return true;
#else
  return false;
#endif
}

int launcher_world_size() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* s = std::getenv(v)) {
      const int n = std::atoi(s);
      if (n > 0) return n;
    }
  return 0;
}

bool started_by_mpi_launcher() { return sweep_mpi_available() && launcher_world_size() > 0; }

MpiEnvironment::MpiEnvironment() {
#ifdef SPHSHEAR_HAS_MPI
  if (!started_by_mpi_launcher()) return;
  int provided = 0;
  // The ranks' own threads never call MPI; only the thread that runs the sweep does.
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  g_mpi_active = true;
#endif
}

MpiEnvironment::~MpiEnvironment() {
#ifdef SPHSHEAR_HAS_MPI
  if (g_mpi_active) {
    MPI_Finalize();
    g_mpi_active = false;
  }
#endif
}

bool MpiEnvironment::active() { return g_mpi_active; }

SweepComm SweepComm::world() {
  SweepComm c;
#ifdef SPHSHEAR_HAS_MPI
  if (!MpiEnvironment::active()) return c;
  MPI_Comm_rank(MPI_COMM_WORLD, &c.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &c.size_);
  MPI_Comm node;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, c.rank_, MPI_INFO_NULL, &node);
  MPI_Comm_rank(node, &c.local_rank_);
  MPI_Comm_size(node, &c.local_size_);
  MPI_Comm_free(&node);
#endif
  return c;
}

void SweepComm::broadcast(std::vector<std::int64_t>& values) const {
#ifdef SPHSHEAR_HAS_MPI
  if (size_ > 1) MPI_Bcast(values.data(), static_cast<int>(values.size()), MPI_INT64_T, 0, MPI_COMM_WORLD);
#else
  (void)values;
#endif
}

namespace {
constexpr int kTag = 71;  // the sweep's messages
}

void SweepComm::send(const SweepMessage& m) const {
#ifdef SPHSHEAR_HAS_MPI
  if (size_ <= 1 || rank_ == 0) return;
  std::ostringstream out;
  out << static_cast<int>(m.kind) << ' ' << m.job << ' ' << m.status << ' ' << m.steps << '\n' << m.text;
  const std::string s = out.str();
  MPI_Send(s.data(), static_cast<int>(s.size()), MPI_CHAR, 0, kTag, MPI_COMM_WORLD);
#else
  (void)m;
#endif
}

bool SweepComm::receive(SweepMessage& m) const {
#ifdef SPHSHEAR_HAS_MPI
  if (size_ <= 1 || rank_ != 0) return false;
  int flag = 0;
  MPI_Status st;
  MPI_Iprobe(MPI_ANY_SOURCE, kTag, MPI_COMM_WORLD, &flag, &st);
  if (!flag) return false;
  int count = 0;
  MPI_Get_count(&st, MPI_CHAR, &count);
  std::string s(static_cast<std::size_t>(count), '\0');
  MPI_Recv(s.data(), count, MPI_CHAR, st.MPI_SOURCE, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  std::istringstream in(s);
  int kind = 0;
  in >> kind >> m.job >> m.status >> m.steps;
  if (!in || kind < SweepMessage::Ended || kind > SweepMessage::Progress)
    throw std::runtime_error("sweep: a message from rank " + std::to_string(st.MPI_SOURCE) + " is not readable");
  m.kind = static_cast<SweepMessage::Kind>(kind);
  m.from = st.MPI_SOURCE;
  in.get();  // the newline
  m.text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return true;
#else
  (void)m;
  return false;
#endif
}

std::int64_t SweepComm::max(std::int64_t value) const {
#ifdef SPHSHEAR_HAS_MPI
  if (size_ > 1) {
    std::int64_t out = value;
    MPI_Allreduce(&value, &out, 1, MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD);
    return out;
  }
#endif
  return value;
}

void SweepComm::barrier() const {
#ifdef SPHSHEAR_HAS_MPI
  if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

std::vector<int> share_out(const std::vector<std::int64_t>& cost, int ranks) {
  std::vector<int> out(cost.size(), 0);
  if (ranks <= 1) return out;
  std::vector<std::size_t> order(cost.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return cost[a] > cost[b]; });
  std::vector<std::int64_t> load(static_cast<std::size_t>(ranks), 0);
  for (std::size_t j : order) {
    const auto least = std::min_element(load.begin(), load.end());
    out[j] = static_cast<int>(least - load.begin());
    *least += cost[j];
  }
  return out;
}

}  // namespace sph

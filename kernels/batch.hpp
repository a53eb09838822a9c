// The batch every kernel works on: K members (independent simulations with the same particle count n) stored
// one after another in the same Views (particle g = k n + i is particle i of member k), a table of per-member
// constants, and the list of members a launch works on. A single run is a batch of one member; the ensemble
// engine (src/engine/ensemble.hpp) is a batch of many, advanced by the same launches.
//
// Work item t of a launch maps to member tasks(t / n) and its particle t % n: one flat range over all
// particles of all members in the launch, so a launch fills the machine whatever K is.
#pragma once

#include <cstdint>

#include <Kokkos_Core.hpp>

#include "math.hpp"
#include "pair_geometry.hpp"
#include "sph_params.hpp"
#include "types.hpp"

namespace sph {

// The phases of a member in the device-resident step (MemberData::phase, Ensemble::advance).
constexpr int kPhaseIdle = 0;      // not stepping now (at its target step, or waiting): the launches skip it
constexpr int kPhaseInStep = 1;    // the step's launches work on it (always so in host-driven steps)
constexpr int kPhaseOverflow = 2;  // its new stored list overflowed: the launches skip it, the host completes the step

// Per-member constants of one step (plain data; the host rewrites the table before each step, or, in the
// device-resident step, before a stretch of steps that the kick launch then advances itself).
struct MemberData {
  SPHParams params{};
  double L = 0.0;                   // box edge
  double offset = 0.0;              // Lees–Edwards offset delta in [0, L) at the current time (0: periodic)
  double jump = 0.0;                // velocity jump shear_rate L across the x faces (0: periodic)
  double shear_rate = 0.0;          // of the streaming velocity, for peculiar velocities (0: periodic)
  double dt = 0.0;                  // time step
  double list_cutoff = 0.0;         // range of the stored (Verlet) neighbour list: 2h + skin
  double strain_since_build = 0.0;  // shear_rate (t - t_build) of the stored list
  double pair_range = 0.0;          // range of the pair list filtered from it: 2h + pair skin (0: 2h)
  double strain_since_filter = 0.0; // shear_rate (t - t_filter) of the pair list
  int blocks = 1;                   // row blocks of the member's half lists (block_start; 1: none)
  // The device-resident step (Ensemble::advance): the member's step counters, which the kick launch advances
  // on the device (advance_member), the step it stops at, and what the step's launches do for it.
  std::int64_t step = 0, build_step = 0, filter_step = 0, target = 0;
  std::int64_t builds = 0, filters = 0;
  int phase = kPhaseInStep;
  int rebuild = 0;   // the stored list is built in this step (the resident build launches)
  int refilter = 0;  // the pair list is filtered in this step (the resident filter launch)
};

// The record of a member one step on: its step, Lees–Edwards offset and strains since the lists' build and
// filter, from the same expressions as the host's (Ensemble::offset, write_member_table), so the same bits.
KOKKOS_INLINE_FUNCTION void advance_member(MemberData& m) {
  m.step += 1;
  const double gamma = m.shear_rate * m.dt * static_cast<double>(m.step);
  m.offset = m.L * (gamma - math::floor(gamma));
  m.strain_since_build = m.shear_rate * m.dt * static_cast<double>(m.step - m.build_step);
  m.strain_since_filter = m.shear_rate * m.dt * static_cast<double>(m.step - m.filter_step);
}

// Row blocks of a member of n particles (MemberData::blocks = S): block s holds its particles
// ceil(s n / S) .. ceil((s + 1) n / S) - 1 (block_start(n, S, s) .. block_start(n, S, s + 1) - 1), and
// particle i of the member lies in block block_of(i, n, S). A half list built with S > 1 blocks holds each
// pair of two particles of the same block once (the forward half of the stencil) and each pair of particles
// of two blocks in both rows (kernels/cell_list.hpp), so that the work item of a block writes only its own
// particles' sums (kernels/pair_scatter.hpp).
KOKKOS_INLINE_FUNCTION int block_start(const int n, const int S, const int s) {
  return static_cast<int>((static_cast<long long>(s) * n + S - 1) / S);
}
KOKKOS_INLINE_FUNCTION int block_of(const int i, const int n, const int S) {
  return static_cast<int>(static_cast<long long>(i) * S / n);
}
// The global particle range [first, last) of block s of member k (block_range), or of the block of
// particle g (global index) of member k (block_range_of).
struct RowRange {
  int first, last;
  KOKKOS_INLINE_FUNCTION bool contains(const int j) const { return first <= j && j < last; }
};
KOKKOS_INLINE_FUNCTION RowRange block_range(const int k, const int n, const int S, const int s) {
  return RowRange{k * n + block_start(n, S, s), k * n + block_start(n, S, s + 1)};
}
KOKKOS_INLINE_FUNCTION RowRange block_range_of(const int g, const int k, const int n, const int S) {
  return block_range(k, n, S, block_of(g - k * n, n, S));
}

// The pair geometry of a member: the box type is a compile-time choice of the launch.
template <class Box>
struct BoxOf;
template <>
struct BoxOf<LeesEdwardsBox> {
  KOKKOS_INLINE_FUNCTION static LeesEdwardsBox make(const MemberData& m) { return LeesEdwardsBox{m.L, m.offset, m.jump}; }
};
template <>
struct BoxOf<PeriodicBox> {
  KOKKOS_INLINE_FUNCTION static PeriodicBox make(const MemberData& m) { return PeriodicBox{m.L}; }
};

// The members' particle fields (K n entries each).
template <class MemorySpace>
struct Fields {
  VectorView<MemorySpace> x, v, v_pred, a;
  ScalarView<MemorySpace> rho, p;
  ScalarView<MemorySpace> p_over_rho2;  // P_i / rho_i^2, once per particle for the pair loops
  ScalarView<MemorySpace> inv_rho;      // 1 / rho_i
  VectorView<MemorySpace> x_ref;        // positions when the stored neighbour list was built
  VectorView<MemorySpace> x_filter;     // positions when the pair list was filtered from it
};

template <class MemorySpace>
Fields<MemorySpace> make_fields(int total) {
  Fields<MemorySpace> f;
  f.x = VectorView<MemorySpace>("sph::x", total);
  f.v = VectorView<MemorySpace>("sph::v", total);
  f.v_pred = VectorView<MemorySpace>("sph::v_pred", total);
  f.a = VectorView<MemorySpace>("sph::a", total);
  f.rho = ScalarView<MemorySpace>("sph::rho", total);
  f.p = ScalarView<MemorySpace>("sph::pressure", total);
  f.p_over_rho2 = ScalarView<MemorySpace>("sph::p_over_rho2", total);
  f.inv_rho = ScalarView<MemorySpace>("sph::inv_rho", total);
  f.x_ref = VectorView<MemorySpace>("sph::x_ref", total);
  f.x_filter = VectorView<MemorySpace>("sph::x_filter", total);
  return f;
}

template <class MemorySpace>
struct Batch {
  int n = 0;                                             // particles per member
  Kokkos::View<const MemberData*, MemorySpace> members;  // all K members
  IndexView<MemorySpace> tasks;                          // the members this launch works on
  int n_tasks = 0;
  // Row blocks (MemberData::blocks): work items per member of the launches by blocks (at least the largest
  // MemberData::blocks of the task members; items past a member's blocks do nothing), and the blocks of the
  // task members in all (how many of those items work).
  int max_blocks = 1;
  int block_items = 0;
  bool blocked = false;  // a task member has more than one block

  int work() const { return n * n_tasks; }
  KOKKOS_INLINE_FUNCTION int member(const int t) const { return tasks(t / n); }
  KOKKOS_INLINE_FUNCTION int particle(const int t) const { return tasks(t / n) * n + t % n; }
};

// A batch of one member (tests, benchmarks, the packing stage): allocates its two small Views.
template <class MemorySpace>
Batch<MemorySpace> single_member_batch(const MemberData& m, int n) {
  Kokkos::View<MemberData*, MemorySpace> members("sph::member", 1);
  IndexView<MemorySpace> tasks("sph::tasks", 1);  // zero-initialised: member 0
  auto mh = Kokkos::create_mirror_view(members);
  mh(0) = m;
  Kokkos::deep_copy(members, mh);
  Batch<MemorySpace> b;
  b.n = n;
  b.members = members;
  b.tasks = tasks;
  b.n_tasks = 1;
  b.max_blocks = b.block_items = m.blocks;
  b.blocked = m.blocks > 1;
  return b;
}

// The geometry part of a member from a box (the other fields stay zero).
inline MemberData member_geometry(const LeesEdwardsBox& box, double list_cutoff) {
  MemberData m;
  m.L = box.L;
  m.offset = box.offset;
  m.jump = box.jump;
  m.list_cutoff = list_cutoff;
  return m;
}
inline MemberData member_geometry(const PeriodicBox& box, double list_cutoff) {
  MemberData m;
  m.L = box.L;
  m.list_cutoff = list_cutoff;
  return m;
}

// Team policy over `league` members for per-member reductions: on host backends the threads are shared out
// among the members (a lone member gets them all), on GPUs the backend picks the team size. Properties are
// further policy traits (e.g. Kokkos::LaunchBounds).
template <class... Properties, class ExecutionSpace>
Kokkos::TeamPolicy<ExecutionSpace, Properties...> member_team_policy(const ExecutionSpace& exec, int league) {
  using Policy = Kokkos::TeamPolicy<ExecutionSpace, Properties...>;
  if constexpr (Kokkos::SpaceAccessibility<Kokkos::HostSpace, typename ExecutionSpace::memory_space>::accessible) {
    const int threads = exec.concurrency();
    const int team = league >= threads ? 1 : threads / (league > 0 ? league : 1);
    return Policy(exec, league, team);
  } else {
    return Policy(exec, league, Kokkos::AUTO);
  }
}

}  // namespace sph

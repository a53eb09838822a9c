#include "engine/ensemble.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <fmt/format.h>

#include "density.hpp"
#include "forces.hpp"
#include "integrate.hpp"
#include "pair_geometry.hpp"
#include "reorder.hpp"

namespace sph {

Tensor to_tensor(const Tensor3& t, double inv_volume) {
  Tensor out;
  for (int k = 0; k < 9; ++k) out[k] = t.t[k] * inv_volume;
  return out;
}

std::vector<double> lattice_positions(const Config& config) {
  const Derived d = derive(config);
  const int side = static_cast<int>(config.particles.n_per_side);
  const double s = d.s, half = 0.5 * d.L;
  std::vector<double> x(3 * static_cast<std::size_t>(d.n_particles));
  int i = 0;
  for (int ix = 0; ix < side; ++ix)
    for (int iy = 0; iy < side; ++iy)
      for (int iz = 0; iz < side; ++iz, ++i) {
        x[3 * i + 0] = (ix + 0.5) * s - half;
        x[3 * i + 1] = (iy + 0.5) * s - half;
        x[3 * i + 2] = (iz + 0.5) * s - half;
      }
  return x;
}

namespace {

using Clock = std::chrono::steady_clock;

// Whether an engine with its fields in memory space M takes the host's paths (half lists, kept pair geometry,
// a copy of the scatter per thread, the vectorised rows): M is the host's own space. A device, or the emulated
// device of the tests (src/engine/device_emulation.hpp), takes the device paths.
template <class M>
constexpr bool is_host_backend() {
  return kHostMemory<M>;
}

// Times one phase of a step into `slot` when a timer is set (fenced), runs it plainly otherwise.
template <class E, class F>
void timed(const E& exec, double* slot, F&& f) {
  if (!slot) {
    f();
    return;
  }
  exec.fence();
  const auto t0 = Clock::now();
  f();
  exec.fence();
  *slot += std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

template <class E, class M>
Ensemble<E, M>::Ensemble(const std::vector<Config>& configs, Boundary boundary, const E& exec,
                         const EngineOptions& options)
    : boundary_(boundary), exec_(exec) {
  if (configs.empty()) throw std::invalid_argument("Ensemble: no members");
  for (std::size_t k = 0; k < configs.size(); ++k) {
    Member m;
    m.config = configs[k];
    m.derived = derive(m.config);
    m.dt = m.derived.dt;
    m.rate = boundary == Boundary::Periodic ? 0.0 : m.config.shear.shear_rate;
    m.params.mass = m.derived.mass;
    m.params.h = m.derived.h;
    m.params.eta0 = m.config.fluid.eta0;
    m.params.xi = m.config.fluid.xi;
    m.params.epsilon = m.config.fluid.epsilon;
    m.params.eos = TaitEOS{m.config.fluid.rho0, m.config.fluid.B, m.config.fluid.eos_exponent};
    m.list_cutoff = (2.0 + effective_neighbor_skin(m.config)) * m.derived.h;
    m.pair_range = (2.0 + pair_skin(effective_neighbor_skin(m.config))) * m.derived.h;
    const int n = static_cast<int>(m.derived.n_particles);
    const CellGrid grid = cell_grid(m.derived.L, m.list_cutoff);
    const int nc = grid.nc;
    const bool half = uses_half_list(m.config, is_host_backend<M>());
    m.reorder = uses_reorder(m.config, is_host_backend<M>());
    if (k == 0) {
      n_ = n;
      grid_ = grid;
      skin_ = effective_neighbor_skin(m.config);
      half_ = half;
      kernel_ = m.config.fluid.kernel;
      viscosity_ = m.config.fluid.viscosity;
      with_model([](auto) {});  // a name this build does not have: std::invalid_argument
    } else if (m.config.fluid.kernel != kernel_ || m.config.fluid.viscosity != viscosity_) {
      throw std::invalid_argument(fmt::format(
          "Ensemble: member {} has fluid.kernel = \"{}\" and fluid.viscosity = \"{}\", member 0 \"{}\" and \"{}\" "
          "(members must agree in the pair model)",
          k, m.config.fluid.kernel, m.config.fluid.viscosity, kernel_, viscosity_));
    } else if (n != n_ || nc != grid_.nc || effective_neighbor_skin(m.config) != skin_ || half != half_) {
      throw std::invalid_argument(fmt::format(
          "Ensemble: member {} has {} particles, {} cells per side, run.neighbor_skin = {} and a {} pair list; "
          "member 0 has {}, {}, {} and a {} list (members must agree in particles.n_per_side, particles.h_over_s, "
          "run.neighbor_skin and run.pair_list)",
          k, n, nc, effective_neighbor_skin(m.config), half ? "half" : "full", n_, grid_.nc, skin_,
          half_ ? "half" : "full"));
    }
    members_.push_back(m);
  }
  const int K = size();
  f_ = make_fields<memory_space>(K * n_);
  order_host_.resize(static_cast<std::size_t>(K) * n_);
  for (int k = 0; k < K; ++k)
    for (int i = 0; i < n_; ++i) order_host_[static_cast<std::size_t>(k) * n_ + i] = i;
  order_ = IndexView<memory_space>("sph::particle_order", K * n_);
  {
    auto h = Kokkos::create_mirror_view(order_);
    for (std::size_t s = 0; s < order_host_.size(); ++s) h(s) = order_host_[s];
    Kokkos::deep_copy(order_, h);
  }
  table_ = Kokkos::View<MemberData*, memory_space>("sph::members", K);
  table_host_ = Kokkos::create_mirror_view(table_);
  task_storage_ = IndexView<memory_space>("sph::tasks", K);
  rebuild_storage_ = IndexView<memory_space>("sph::rebuild_tasks", K);
  sample_storage_ = IndexView<memory_space>("sph::sample_tasks", K);
  displacement_ = ScalarView<memory_space>("sph::displacement", K);
  displacement_filter_ = ScalarView<memory_space>("sph::displacement_filter", K);
  filter_storage_ = IndexView<memory_space>("sph::filter_tasks", K);
  sums_ = Kokkos::View<StateSums*, memory_space>("sph::state_sums", K);
  stored_.half = half_;
  geometry_mode_ = options.pair_geometry;
  set_check_every(options.check_every);
  one_launch_ = options.one_launch;
  step_scratch_.items = Kokkos::View<double* [3], Kokkos::HostSpace>("sph::step_items", exec_.concurrency());
  step_scratch_.status = Kokkos::View<int*, Kokkos::HostSpace>("sph::step_status", 1);
  exact_.keep_geometry = geometry_mode_ == PairGeometry::Keep;  // Auto decides in prepare()
  if (half_) {
    density_scatter_ = PairScatter<E>(exec_, K * n_, "sph::density_scatter", is_host_backend<M>());
    force_scatter_ = PairScatter<E>(exec_, 3 * K * n_, "sph::force_scatter", is_host_backend<M>());
    // Row blocks need the launches by blocks: host backends with a copy of the sums per thread.
    if (!density_scatter_.atomic) max_row_blocks_ = std::min(exec_.concurrency(), n_);
  }
  if (options.row_blocks < 0 || options.row_blocks > 4096)
    throw std::invalid_argument(fmt::format("EngineOptions: {} row blocks is not allowed (0: automatic, or 1 to 4096)",
                                            options.row_blocks));
  // Fixed row blocks apply to half lists on host backends (full lists and atomic scatters have none).
  if (const int blocks = options.row_blocks; blocks >= 1 && half_ && !density_scatter_.atomic) {
    if (blocks > n_)
      throw std::invalid_argument(fmt::format("{} row blocks are more than the {} particles of a member", blocks,
                                              n_));
    set_row_blocks(blocks);
  }

  // Lattice at rest.
  for (int k = 0; k < K; ++k) {
    const std::vector<double> x = lattice_positions(members_[k].config);
    set_state(k, x, std::vector<double>(x.size(), 0.0));
  }
}

template <class E, class M>
template <class F>
void Ensemble<E, M>::with_box(F&& f) const {
  if (boundary_ == Boundary::Periodic)
    f(PeriodicBox{0.0});
  else
    f(LeesEdwardsBox{0.0, 0.0, 0.0});
}

template <class E, class M>
template <class F>
void Ensemble<E, M>::with_model(F&& f) const {
  with_pair_model(kernel_, viscosity_, f);
}

template <class E, class M>
double Ensemble<E, M>::offset(int k) const {
  if (boundary_ == Boundary::Periodic) return 0.0;
  const double gamma = strain(k);
  return members_[k].derived.L * (gamma - std::floor(gamma));
}

template <class E, class M>
void Ensemble<E, M>::set_row_blocks(int blocks) {
  if (blocks < 0 || blocks > n_)
    throw std::invalid_argument(fmt::format("set_row_blocks: {} blocks is not allowed: use 0 (automatic) to {} "
                                            "(the particles of a member)", blocks, n_));
  if (blocks > 1 && (!half_ || density_scatter_.atomic))
    throw std::invalid_argument(fmt::format("set_row_blocks: {} blocks need half lists on a host backend "
                                            "(run.pair_list = \"half\" or \"auto\" on the CPU)", blocks));
  row_blocks_ = blocks;
  max_row_blocks_ = std::max(max_row_blocks_, blocks);
}

// Automatic: one block per member while the members alone keep the threads busy
// (PairScatter::members_keep_threads_busy), else the fewest blocks per member that do, at most one per
// thread. Each block's work item writes only its own particles, and a pair of two blocks is computed in
// both rows (about 15 % more pair terms for two blocks of a fresh 1000-particle lattice).
template <class E, class M>
int Ensemble<E, M>::next_row_blocks() const {
  if (row_blocks_ > 0) return row_blocks_;
  if (max_row_blocks_ <= 1) return 1;
  const int threads = exec_.concurrency(), active = std::max(n_active(), 1);
  for (int S = 1; S < max_row_blocks_; ++S)
    if (PairScatter<E>::members_keep_threads_busy(threads, active * S)) return S;
  return max_row_blocks_;
}

template <class E, class M>
void Ensemble<E, M>::set_active(int k, bool active) {
  members_.at(k).active = active;
}

template <class E, class M>
int Ensemble<E, M>::n_active() const {
  return static_cast<int>(std::count_if(members_.begin(), members_.end(), [](const Member& m) { return m.active; }));
}

template <class E, class M>
std::vector<int> Ensemble<E, M>::active_members() const {
  std::vector<int> out;
  for (int k = 0; k < size(); ++k)
    if (members_[k].active) out.push_back(k);
  return out;
}

template <class E, class M>
std::vector<int> Ensemble<E, M>::all_members() const {
  std::vector<int> out(size());
  for (int k = 0; k < size(); ++k) out[k] = k;
  return out;
}

// The per-member constants at each member's current step. Host backends write the table in place (the mirror
// is the View itself); GPU backends copy K small records.
template <class E, class M>
MemberData Ensemble<E, M>::record_of(int k) const {
  const Member& m = members_[k];
  MemberData d;
  d.params = m.params;
  d.L = m.derived.L;
  d.offset = offset(k);
  d.jump = m.rate * m.derived.L;
  d.shear_rate = m.rate;
  d.dt = m.dt;
  d.list_cutoff = m.list_cutoff;
  d.strain_since_build = m.rate * m.dt * static_cast<double>(m.step - m.build_step);
  d.pair_range = m.pair_range;
  d.strain_since_filter = m.rate * m.dt * static_cast<double>(m.step - m.filter_step);
  d.blocks = m.blocks;
  d.step = m.step;
  d.build_step = m.build_step;
  d.filter_step = m.filter_step;
  d.builds = m.builds;
  d.filters = m.filters;
  d.target = m.step;
  d.phase = kPhaseInStep;
  return d;
}

template <class E, class M>
void Ensemble<E, M>::write_member_table() {
  for (int k = 0; k < size(); ++k) table_host_(k) = record_of(k);
  Kokkos::deep_copy(exec_, table_, table_host_);
}

template <class E, class M>
Batch<M> Ensemble<E, M>::batch_of(const std::vector<int>& members, IndexView<memory_space>& storage) {
  auto host = Kokkos::create_mirror_view(storage);
  exec_.fence();  // the previous contents may still be in use by a launch
  for (std::size_t t = 0; t < members.size(); ++t) host(t) = members[t];
  Kokkos::deep_copy(exec_, storage, host);
  Batch<memory_space> b;
  b.n = n_;
  b.members = table_;
  b.tasks = storage;
  b.n_tasks = static_cast<int>(members.size());
  b.max_blocks = max_row_blocks_;  // a rebuild in the same step may change a member's blocks
  count_blocks(b, members);
  return b;
}

// The row blocks of the batch's members now (after a rebuild, which may have changed them).
template <class E, class M>
void Ensemble<E, M>::count_blocks(Batch<memory_space>& b, const std::vector<int>& members) const {
  b.block_items = 0;
  b.blocked = false;
  for (int k : members) {
    b.block_items += members_[k].blocks;
    b.blocked = b.blocked || members_[k].blocks > 1;
  }
}

template <class E, class M>
void Ensemble<E, M>::rebuild_lists(const std::vector<int>& members) {
  if (members.empty()) return;
  rebuild_lists(members, next_row_blocks());
}

template <class E, class M>
void Ensemble<E, M>::rebuild_lists(const std::vector<int>& members, const int blocks) {
  bool changed = false;
  for (int k : members) {
    changed = changed || members_[k].blocks != blocks;
    members_[k].blocks = blocks;
  }
  if (changed) write_member_table();
  // Partner mirrors for members with row blocks (PairScatter::kMirrorParticles).
  if (blocks > 1 && n_ <= PairScatter<E>::kMirrorParticles) {
    const std::size_t total = static_cast<std::size_t>(size()) * n_;
    density_scatter_.reserve_mirrors(3 * total);
    force_scatter_.reserve_mirrors(8 * total);
  }
  const Batch<memory_space> b = batch_of(members, rebuild_storage_);
  build_cell_list(exec_, b, size(), grid_, f_.x, cells_);
  with_box([&](auto box) { build_neighbor_list<decltype(box)>(exec_, b, f_.x, cells_, stored_, f_.x_ref); });
  for (int k : members) {
    members_[k].build_step = members_[k].step;
    ++members_[k].builds;
  }
  if (timer_) timer_->rebuilds += static_cast<std::int64_t>(members.size());
}

// The lists of `members` (docs/physics.md §4). The stored list (range 2h + skin) must hold every pair within
// the pair range 2h + pair skin whenever the pair list may be filtered from it: it is rebuilt when it could
// miss one (needs_rebuild). The pair list (range 2h + pair skin) must hold every pair within 2h: it is
// filtered again when it could miss one, and after every rebuild. With force or skin 0 both are redone.
// Returns the members whose pair list must be filtered (exact_lists_and_density).
template <class E, class M>
std::vector<int> Ensemble<E, M>::update_lists(const std::vector<int>& members, bool force) {
  std::vector<int> rebuild, refilter;
  if (force || skin_ == 0.0) {
    rebuild = members;
    refilter = members;
  } else {
    lists_due(members, rebuild, refilter);
  }
  timed(exec_, timer_ ? &timer_->rebuild : nullptr, [&] {
    // run.reorder: at the kReorderBuilds-th build of a step after the last reordering (not at prepare(), a restore or a test's forced
    // rebuild), the member's particles first go into the order of the cells of their new positions.
    if (!force) {
      std::vector<int> reorder;
      for (int k : rebuild)
        if (reorder_due(k)) reorder.push_back(k);
      if (!reorder.empty()) reorder_by_cells(reorder);
    }
    rebuild_lists(rebuild);
  });
  return refilter;
}

// The members whose stored list must be rebuilt (`rebuild`) and whose pair list must be filtered
// (`refilter`, the rebuilt ones included), from D and D_f of this step's kick_drift launch
// (kick_drift_and_displacement, or the step's single launch: kernels/step_launch.hpp, which makes the same
// tests).
template <class E, class M>
void Ensemble<E, M>::lists_due(const std::vector<int>& members, std::vector<int>& rebuild,
                            std::vector<int>& refilter) const {
  auto disp = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), displacement_);
  auto disp_filter = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), displacement_filter_);
  const int blocks = next_row_blocks();
  for (int k : members) {
    const Member& m = members_[k];
    const double e = m.rate * m.dt * static_cast<double>(m.step - m.build_step);
    const double e_filter = m.rate * m.dt * static_cast<double>(m.step - m.filter_step);
    // A change of the row blocks (the active members or set_row_blocks) takes a rebuild now.
    if (m.blocks != blocks || needs_rebuild(m.pair_range, m.list_cutoff, e, disp(k))) {
      rebuild.push_back(k);
      refilter.push_back(k);
    } else if (needs_rebuild(m.params.cutoff(), m.pair_range, e_filter, disp_filter(k))) {
      refilter.push_back(k);
    }
  }
}

// Whether the whole step of batch b can run as one launch (kernels/step_launch.hpp): a host backend, stored
// lists with a skin, no step timer (which times the phases one by one), and every member keeping its row
// blocks (a change takes a rebuild first).
template <class E, class M>
bool Ensemble<E, M>::step_in_one_launch_applies(const Batch<memory_space>& b, const std::vector<int>& members) const {
  if constexpr (kHostMemory<memory_space>) {
    if (!one_launch_ || timer_ || skin_ == 0.0) return false;
    const int blocks = next_row_blocks();
    for (int k : members)
      if (members_[k].blocks != blocks) return false;
    return step_launch_applies(exec_, b, exact_, density_scatter_, force_scatter_);
  } else {
    return false;
  }
}

// The pair lists of `refilter` from the stored ones, then density, pressure and (with predict) the predictor
// of the batch's members from their pair lists (with the pair geometry when kept; kernels/density.hpp).
template <class E, class M>
void Ensemble<E, M>::exact_lists_and_density(const Batch<memory_space>& b, const std::vector<int>& refilter, bool predict) {
  with_box([&](auto box) {
    using Box = decltype(box);
    if (!refilter.empty()) {
      timed(exec_, timer_ ? &timer_->filter : nullptr, [&] {
        const Batch<memory_space> fb = batch_of(refilter, filter_storage_);
        filter_pairs<Box>(exec_, fb, f_.x, f_.x_filter, stored_, exact_);
      });
      for (int k : refilter) {
        members_[k].filter_step = members_[k].step;
        ++members_[k].filters;
      }
      if (timer_) timer_->filters += static_cast<std::int64_t>(refilter.size());
    }
    timed(exec_, timer_ ? &timer_->density : nullptr,
          [&] { with_model([&](auto model) { compute_density<Box, typename decltype(model)::Kernel>(exec_, b, f_, exact_, predict, density_scatter_); }); });
  });
}

template <class E, class M>
void Ensemble<E, M>::prepare() {
  write_member_table();
  const std::vector<int> all = all_members();
  Batch<memory_space> b = batch_of(all, task_storage_);
  const std::vector<int> refilter = update_lists(all, true);
  count_blocks(b, all);
  exact_lists_and_density(b, refilter, false);
  // Auto: from the size the pair lists have now that they are filled (the next density pass allocates it).
  exact_.keep_geometry = keep_pair_geometry(geometry_mode_, static_cast<double>(exact_.counts.extent(0)),
                                            exact_.capacity, exec_.concurrency(), is_host_backend<M>());
  with_box([&](auto box) { with_model([&](auto model) { compute_accelerations<decltype(box), decltype(model)>(exec_, b, f_, f_.v, exact_, false, force_scatter_); }); });
  exec_.fence();
}

template <class E, class M>
void Ensemble<E, M>::step() {
  step_members(active_members());
}

template <class E, class M>
void Ensemble<E, M>::step_members(const std::vector<int>& members) {
  if (members.empty()) return;
  for (int k : members) {
    ++members_[k].step;
    members_[k].geometry_unfilled = false;  // this step's density pass fills its rows
  }
  write_member_table();  // offsets at the new time, for the remap and the pair geometry
  Batch<memory_space> b = batch_of(members, task_storage_);
  bool kicked = false;
  if constexpr (kHostMemory<memory_space>) {
    // The kept pair geometry gets its room before the density pass of the launch fills it (as
    // compute_density does; prepare() decides to keep it after its own density pass).
    if (exact_.keep_geometry && !exact_.has_geometry() && exact_.capacity > 0)
      detail::reserve_rows(exec_, exact_, size() * n_, exact_.capacity);
    if (step_in_one_launch_applies(b, members)) {
      StepLaunchStatus status = kStepListsDue;
      with_box([&](auto box) {
        with_model([&](auto model) { status = step_in_one_launch<decltype(box), decltype(model)>(exec_, b, f_, stored_, exact_, density_scatter_, force_scatter_,
                                                   displacement_, displacement_filter_, step_scratch_); });
      });
      if (status == kStepDone) {
        // No stored list was due; the pair lists that were are filtered.
        std::vector<int> rebuild, refilter;
        lists_due(members, rebuild, refilter);
        if (!refilter.empty()) {
          int largest = 0;
          for (int u = 0; u < static_cast<int>(step_scratch_.items.extent(0)); ++u)
            largest = std::max(largest, static_cast<int>(step_scratch_.items(u, 2)));
          exact_.max_neighbors = largest;
        }
        for (int k : refilter) {
          members_[k].filter_step = members_[k].step;
          ++members_[k].filters;
        }
        ++one_launch_steps_;
        return;
      }
      kicked = true;  // the launch stopped after kick_drift: the lists and the rest of the step follow
    }
  }
  // With a skin the rebuild test runs in the kick_drift launch (its time counts as kick_drift's).
  const bool measure = skin_ != 0.0;
  if (!kicked)
    timed(exec_, timer_ ? &timer_->kick_drift : nullptr, [&] {
      if (measure)
        with_box([&](auto box) {
          kick_drift_and_displacement<decltype(box)>(exec_, b, f_, displacement_, displacement_filter_);
        });
      else
        kick_drift(exec_, b, f_);
    });
  const std::vector<int> refilter = update_lists(members, false);
  count_blocks(b, members);
  exact_lists_and_density(b, refilter, true);
  timed(exec_, timer_ ? &timer_->forces : nullptr, [&] {
    with_box([&](auto box) { with_model([&](auto model) { compute_accelerations<decltype(box), decltype(model)>(exec_, b, f_, f_.v_pred, exact_, true, force_scatter_); }); });
  });
  if (timer_) ++timer_->steps;
  exec_.fence();
}

template <class E, class M>
void Ensemble<E, M>::set_check_every(int steps) {
  if (steps < 1 || steps > 1000000)
    throw std::invalid_argument(fmt::format("set_check_every: {} steps is not allowed (1 to 1000000)", steps));
  check_every_ = steps;
}

template <class E, class M>
bool Ensemble<E, M>::resident_steps_apply() const {
  // The host's own memory keeps the host-driven step (its one-launch step, row blocks, kept pair geometry).
  return !is_host_backend<M>() && skin_ != 0.0 && !timer_ && !exact_.keep_geometry;
}

template <class E, class M>
void Ensemble<E, M>::advance(const std::vector<std::int64_t>& target) {
  if (target.size() != members_.size())
    throw std::invalid_argument(fmt::format("advance: {} targets for {} members", target.size(), members_.size()));
  auto below = [&] {
    std::vector<int> out;
    for (int k = 0; k < size(); ++k)
      if (members_[k].active && members_[k].step < target[k]) out.push_back(k);
    return out;
  };
  if (!resident_steps_apply()) {
    for (std::vector<int> members = below(); !members.empty(); members = below()) step_members(members);
    return;
  }
  std::vector<int> members = below();
  if (members.empty()) return;
  // Particles due for a reordering get it now, at the host's look, with lists built new for them (the step
  // itself cannot move particles: the kick launch decides on the lists per member, on the device).
  {
    std::vector<int> reorder;
    for (int k : members)
      if (reorder_due(k)) reorder.push_back(k);
    if (!reorder.empty()) {
      write_member_table();
      reorder_by_cells(reorder);
      rebuild_lists(reorder);
      with_box([&](auto box) {
        const Batch<memory_space> fb = batch_of(reorder, filter_storage_);
        filter_pairs<decltype(box)>(exec_, fb, f_.x, f_.x_filter, stored_, exact_);
      });
      for (int k : reorder) {
        members_[k].filter_step = members_[k].step;
        ++members_[k].filters;
      }
    }
  }
  // The pair list must hold whatever the stored list holds (the resident filter does not look at its rows).
  if (exact_.capacity < stored_.capacity) detail::reserve_rows(exec_, exact_, size() * n_, stored_.capacity);
  write_resident_table(target);
  const Batch<memory_space> b = batch_of(members, task_storage_);
  for (;;) {
    std::int64_t left = 0;
    for (int k : members) left = std::max(left, target[k] - members_[k].step);
    if (left <= 0) break;
    const std::int64_t steps = std::min<std::int64_t>(left, check_every_);
    for (std::int64_t s = 0; s < steps; ++s) resident_step(b);
    read_resident_table(target);
  }
  write_member_table();  // the host-driven form again, for what follows (samples, snapshots, step())
}

// Every member's record for the resident steps: its counters and geometry at its current step (as the host
// writes them for a step), its target (its current step for a member that does not step now), kPhaseInStep.
template <class E, class M>
void Ensemble<E, M>::write_resident_table(const std::vector<std::int64_t>& target) {
  for (int k = 0; k < size(); ++k) {
    MemberData d = record_of(k);
    if (members_[k].active) d.target = std::max(members_[k].step, target[k]);
    table_host_(k) = d;
  }
  Kokkos::deep_copy(exec_, table_, table_host_);
}

// One step of the batch's members on the device: kick with the lists' decision, the build of the stored lists
// that are due, the filter of the pair lists that are due, density with the predictor, forces with the final
// kick. Nothing comes back to the host.
template <class E, class M>
void Ensemble<E, M>::resident_step(const Batch<memory_space>& b) {
  with_box([&](auto box) {
    using Box = decltype(box);
    kick_drift_resident<Box>(exec_, b, table_, f_, cells_.fill, cells_.ncells, displacement_, displacement_filter_);
    rebuild_resident<Box>(exec_, b, table_, f_.x, cells_, stored_, f_.x_ref, resident_overflow_limit_);
    filter_resident<Box>(exec_, b, f_.x, f_.x_filter, stored_, exact_);
    with_model([&](auto model) { compute_density<Box, typename decltype(model)::Kernel>(exec_, b, f_, exact_, true, density_scatter_); });
    with_model([&](auto model) { compute_accelerations<Box, decltype(model)>(exec_, b, f_, f_.v_pred, exact_, true, force_scatter_); });
  });
  ++resident_steps_;
}

// The host's look: the members' counters from their records (one copy), and the step of each member whose
// stored list overflowed completed as the host-driven step would (a build that grows the list, the filter,
// density, forces); the records then go back for the steps that follow.
template <class E, class M>
void Ensemble<E, M>::read_resident_table(const std::vector<std::int64_t>& target) {
  Kokkos::deep_copy(exec_, table_host_, table_);
  exec_.fence();
  ++resident_checks_;
  std::vector<int> overflow;
  for (int k = 0; k < size(); ++k) {
    const MemberData& d = table_host_(k);
    Member& m = members_[k];
    m.step = d.step;
    m.build_step = d.build_step;
    m.builds = d.builds;
    m.filter_step = d.filter_step;
    m.filters = d.filters;
    if (d.phase == kPhaseOverflow) overflow.push_back(k);
  }
  if (overflow.empty()) return;
  // The kick launch counted this step's build and filter; the host's build and filter count them again.
  for (int k : overflow) {
    members_[k].builds -= 1;
    members_[k].filters -= 1;
  }
  write_member_table();
  rebuild_lists(overflow);
  Batch<memory_space> ob = batch_of(overflow, sample_storage_);
  exact_lists_and_density(ob, overflow, true);
  with_box([&](auto box) {
    with_model([&](auto model) { compute_accelerations<decltype(box), decltype(model)>(exec_, ob, f_, f_.v_pred, exact_, true, force_scatter_); });
  });
  if (exact_.capacity < stored_.capacity) detail::reserve_rows(exec_, exact_, size() * n_, stored_.capacity);
  write_resident_table(target);
}

template <class E, class M>
std::vector<StateSums> Ensemble<E, M>::sums(const std::vector<int>& members) {
  write_member_table();
  const Batch<memory_space> b = batch_of(members, sample_storage_);
  with_box([&](auto box) { with_model([&](auto model) { reduce_states<decltype(box), decltype(model)>(exec_, b, f_, exact_, sums_); }); });
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), sums_);
  std::vector<StateSums> out;
  for (int k : members) out.push_back(host(k));
  return out;
}

template <class E, class M>
Sample Ensemble<E, M>::sample_from(int k, const StateSums& s) const {
  const Member& m = members_[k];
  const double inv_v = 1.0 / m.derived.volume;
  Sample out;
  out.step = m.step;
  out.time = time(k);
  out.strain = strain(k);
  out.stress_kinetic = to_tensor(s.kinetic, inv_v);
  out.stress_potential = to_tensor(s.potential, inv_v);
  out.stress_dissipative = to_tensor(s.dissipative, inv_v);
  out.density_mean = s.density / n_;
  out.pressure_eos_mean = s.pressure / n_;
  out.kinetic_energy_peculiar = s.kinetic_energy_peculiar;
  out.row_blocks = m.blocks;
  return out;
}


// A cell list of the members' positions now (the same grid as the stored lists), and each member's slots
// refilled in its cell order: slot p of member k takes the particle that is p-th in k's cells (cells in
// order, each sorted by slot), with its x, v, a, rho and P; the order moves along. The lists, x_ref and x_filter
// of these members are made again next (rebuild_lists, the filter), and the scatter sums hold nothing between
// launches, so nothing else follows a particle.
template <class E, class M>
void Ensemble<E, M>::reorder_by_cells(const std::vector<int>& members) {
  const int total = size() * n_;
  if (reorder_scratch_.x.extent(0) != static_cast<std::size_t>(total)) {
    reorder_scratch_.x = VectorView<memory_space>("sph::reorder_x", total);
    reorder_scratch_.v = VectorView<memory_space>("sph::reorder_v", total);
    reorder_scratch_.a = VectorView<memory_space>("sph::reorder_a", total);
    reorder_scratch_.rho = ScalarView<memory_space>("sph::reorder_rho", total);
    reorder_scratch_.p = ScalarView<memory_space>("sph::reorder_p", total);
    order_scratch_ = IndexView<memory_space>("sph::reorder_order", total);
  }
  const Batch<memory_space> b = batch_of(members, rebuild_storage_);
  build_cell_list(exec_, b, size(), grid_, f_.x, cells_);
  sph::reorder_by_cells(exec_, b, cells_, f_, reorder_scratch_, order_, order_scratch_);
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), order_);
  for (int k : members) {
    for (int i = 0; i < n_; ++i) order_host_[static_cast<std::size_t>(k) * n_ + i] = host(k * n_ + i);
    ++members_[k].reorders;
  }
}

template <class E, class M>
bool Ensemble<E, M>::reorder_due(int k) const {
  const Member& m = members_[k];
  return m.reorder && m.builds >= (m.reorders + 1) * kReorderBuilds;
}

template <class E, class M>
std::vector<int> Ensemble<E, M>::particle_order(int k) const {
  const auto first = order_host_.begin() + static_cast<std::ptrdiff_t>(k) * n_;
  return std::vector<int>(first, first + n_);
}

template <class E, class M>
std::vector<double> Ensemble<E, M>::rows3(const VectorView<memory_space>& view, int k) const {
  exec_.fence();
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
  std::vector<double> out(3 * static_cast<std::size_t>(n_));
  const int* order = order_host_.data() + static_cast<std::size_t>(k) * n_;
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < 3; ++a) out[3 * static_cast<std::size_t>(order[s]) + a] = host(k * n_ + s, a);
  return out;
}

template <class E, class M>
std::vector<double> Ensemble<E, M>::rows1(const ScalarView<memory_space>& view, int k) const {
  exec_.fence();
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
  std::vector<double> out(static_cast<std::size_t>(n_));
  const int* order = order_host_.data() + static_cast<std::size_t>(k) * n_;
  for (int s = 0; s < n_; ++s) out[order[s]] = host(k * n_ + s);
  return out;
}

template <class E, class M>
void Ensemble<E, M>::set_state(int k, const std::vector<double>& x, const std::vector<double>& v) {
  if (x.size() != 3 * static_cast<std::size_t>(n_) || v.size() != x.size())
    throw std::invalid_argument(fmt::format("set_state: expected {} values, got {} and {}", 3 * n_, x.size(), v.size()));
  const double L = members_.at(k).derived.L;
  exec_.fence();
  auto xh = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), f_.x);
  auto vh = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), f_.v);
  const int* order = order_host_.data() + static_cast<std::size_t>(k) * n_;
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < 3; ++a) {
      const std::size_t i = static_cast<std::size_t>(order[s]);
      double xa = x[3 * i + a];
      xa -= L * std::floor((xa + 0.5 * L) / L);
      xh(k * n_ + s, a) = xa;
      vh(k * n_ + s, a) = v[3 * i + a];
    }
  Kokkos::deep_copy(f_.x, xh);
  Kokkos::deep_copy(f_.v, vh);
}

template <class E, class M>
void Ensemble<E, M>::write_rows(const VectorView<memory_space>& view, int k, const std::vector<double>& values) {
  exec_.fence();
  auto host = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), view);
  const int* order = order_host_.data() + static_cast<std::size_t>(k) * n_;
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < 3; ++a) host(k * n_ + s, a) = values[3 * static_cast<std::size_t>(order[s]) + a];
  Kokkos::deep_copy(view, host);
}

template <class E, class M>
MemberState Ensemble<E, M>::member_state(int k) const {
  const Member& m = members_.at(k);
  MemberState s;
  s.step = m.step;
  s.build_step = m.build_step;
  s.builds = m.builds;
  s.filter_step = m.filter_step;
  s.filters = m.filters;
  s.row_blocks = m.blocks;
  s.reorders = m.reorders;
  s.dt = m.dt;
  s.x = rows3(f_.x, k);
  s.v = rows3(f_.v, k);
  s.a = rows3(f_.a, k);
  s.x_ref = rows3(f_.x_ref, k);
  s.x_filter = rows3(f_.x_filter, k);
  s.order = particle_order(k);
  bool identity = true;
  for (int i = 0; i < n_ && identity; ++i) identity = s.order[i] == i;
  if (identity) s.order.clear();
  return s;
}

// The lists are made again as they were made: the stored list from x_ref with the member's offset at
// build_step and its row blocks of then, the pair list from that stored list with x_filter at filter_step.
// Both are functions of those inputs alone (cells sorted by particle index, rows in a fixed order:
// kernels/cell_list.hpp), so they come out equal to the lists the state was stepped with.
template <class E, class M>
void Ensemble<E, M>::restore_member_state(int k, const MemberState& s) {
  Member& m = members_.at(k);
  const std::size_t values = 3 * static_cast<std::size_t>(n_);
  for (const std::vector<double>* v : {&s.x, &s.v, &s.a, &s.x_ref, &s.x_filter})
    if (v->size() != values)
      throw std::invalid_argument(fmt::format("restore_member_state: a field holds {} values, the member has {} "
                                              "particles ({} values)", v->size(), n_, values));
  if (s.dt != m.dt)
    throw std::invalid_argument(fmt::format("restore_member_state: the state's time step {:.17g} s is not the "
                                            "member's {:.17g} s", s.dt, m.dt));
  if (s.step < 0 || s.build_step < 0 || s.filter_step < 0 || s.build_step > s.filter_step || s.filter_step > s.step)
    throw std::invalid_argument(fmt::format("restore_member_state: steps out of order (build {}, filter {}, "
                                            "state {})", s.build_step, s.filter_step, s.step));
  if (s.row_blocks < 1 || s.row_blocks > n_)
    throw std::invalid_argument(fmt::format("restore_member_state: {} row blocks for {} particles", s.row_blocks, n_));
  // A state taken with more threads than this engine has gets the blocks it can have (and, as after any
  // change of the blocks, new lists at its next step: the same physics, not the same bits).
  const int blocks = half_ ? std::min(static_cast<int>(s.row_blocks), max_row_blocks_) : 1;
  const std::vector<int> one{k};
  // The particles' order of the state (a permutation of 0 .. n-1), then every field by particle through it.
  {
    std::vector<int> order(static_cast<std::size_t>(n_));
    if (s.order.empty()) {
      for (int i = 0; i < n_; ++i) order[i] = i;
    } else {
      std::vector<char> seen(static_cast<std::size_t>(n_), 0);
      if (s.order.size() != static_cast<std::size_t>(n_))
        throw std::invalid_argument(fmt::format("restore_member_state: a particle order of {} entries for {} "
                                                "particles", s.order.size(), n_));
      for (int i = 0; i < n_; ++i) {
        const int p = s.order[i];
        if (p < 0 || p >= n_ || seen[p])
          throw std::invalid_argument("restore_member_state: the particle order is not a permutation");
        seen[p] = 1;
        order[i] = p;
      }
    }
    std::copy(order.begin(), order.end(), order_host_.begin() + static_cast<std::ptrdiff_t>(k) * n_);
    exec_.fence();
    auto h = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), order_);
    for (int i = 0; i < n_; ++i) h(k * n_ + i) = order[i];
    Kokkos::deep_copy(order_, h);
  }
  // Whether the filter below allocates the storage of the pair geometry (see the density pass at the end).
  const bool allocates = exact_.keep_geometry && !exact_.has_geometry();
  // The stored list.
  write_rows(f_.x, k, s.x_ref);
  m.step = s.build_step;
  write_member_table();
  rebuild_lists(one, blocks);
  // The pair list.
  write_rows(f_.x, k, s.x_filter);
  m.step = s.filter_step;
  write_member_table();
  with_box([&](auto box) {
    const Batch<memory_space> fb = batch_of(one, filter_storage_);
    filter_pairs<decltype(box)>(exec_, fb, f_.x, f_.x_filter, stored_, exact_);
  });
  // The state, with the densities and pressures of its positions.
  write_rows(f_.x, k, s.x);
  write_rows(f_.v, k, s.v);
  write_rows(f_.a, k, s.a);
  m.step = s.step;
  m.build_step = s.build_step;
  m.builds = s.builds;
  m.filter_step = s.filter_step;
  m.filters = s.filters;
  m.reorders = s.reorders;
  write_member_table();
  // The density pass stores this member's pair geometry. When the filter above allocated that storage (the
  // first after prepare() decided to keep it), the rows of the other members hold nothing yet: until their
  // next step fills them, their snapshots compute the geometry (a member that starts fresh beside continuing
  // ones takes its first snapshot after their restores, as it would have right after prepare()).
  if (allocates)
    for (int j = 0; j < size(); ++j) members_[j].geometry_unfilled = j != k;
  Batch<memory_space> b = batch_of(one, task_storage_);
  with_box([&](auto box) { with_model([&](auto model) { compute_density<decltype(box), typename decltype(model)::Kernel>(exec_, b, f_, exact_, false, density_scatter_); }); });
  exec_.fence();
}

template <class E, class M>
std::vector<double> Ensemble<E, M>::positions(int k) const { return rows3(f_.x, k); }
template <class E, class M>
std::vector<double> Ensemble<E, M>::velocities(int k) const { return rows3(f_.v, k); }
template <class E, class M>
std::vector<double> Ensemble<E, M>::accelerations(int k) const { return rows3(f_.a, k); }
template <class E, class M>
std::vector<double> Ensemble<E, M>::densities(int k) const { return rows1(f_.rho, k); }
template <class E, class M>
std::vector<double> Ensemble<E, M>::pressures(int k) const { return rows1(f_.p, k); }

template <class E, class M>
Snapshot Ensemble<E, M>::snapshot(int k) {
  // Accelerations of the stored state: forces from (x, v) itself, then the integrator's values are restored.
  const std::vector<double> a_keep = accelerations(k);
  write_member_table();
  const Batch<memory_space> b = batch_of({k}, sample_storage_);
  NeighborList<memory_space> pairs = exact_;
  if (members_[k].geometry_unfilled) pairs.keep_geometry = false;  // its rows of the stored geometry are not filled
  with_box([&](auto box) { with_model([&](auto model) { compute_accelerations<decltype(box), decltype(model)>(exec_, b, f_, f_.v, pairs, false, force_scatter_); }); });
  Snapshot out;
  out.step = members_[k].step;
  out.time = time(k);
  out.strain = strain(k);
  out.lees_edwards_offset = offset(k);
  out.n_particles = n_;
  out.position = positions(k);
  out.velocity = velocities(k);
  out.acceleration = accelerations(k);
  out.density = densities(k);
  out.pressure = pressures(k);
  write_rows(f_.a, k, a_keep);
  const Sample s = sample(k);
  out.stress_kinetic = s.stress_kinetic;
  out.stress_potential = s.stress_potential;
  out.stress_dissipative = s.stress_dissipative;
  return out;
}

template <class E, class M>
std::vector<std::vector<int>> Ensemble<E, M>::neighbor_sets(int k) {
  write_member_table();
  Batch<memory_space> b = batch_of({k}, task_storage_);
  const std::vector<int> refilter = update_lists({k}, true);
  count_blocks(b, {k});
  exact_lists_and_density(b, refilter, false);  // the same densities again, same positions
  members_[k].geometry_unfilled = false;
  return current_neighbor_sets(k);
}

template <class E, class M>
std::vector<std::vector<int>> Ensemble<E, M>::current_neighbor_sets(int k) const {
  exec_.fence();
  auto counts = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), exact_.counts);
  auto nb = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), exact_.neighbors);
  auto x = Kokkos::create_mirror_view_and_copy(Kokkos::HostSpace(), f_.x);
  const Member& m = members_[k];
  const double L = m.derived.L, cut = m.params.cutoff();
  const LeesEdwardsBox le{L, offset(k), m.rate * L};
  const PeriodicBox periodic{L};
  std::vector<std::vector<int>> out(n_);
  const int* order = order_host_.data() + static_cast<std::size_t>(k) * n_;  // slot -> particle
  for (int slot = 0; slot < n_; ++slot) {
    const int g = k * n_ + slot, i = order[slot];
    for (int q = 0; q < counts(g); ++q) {
      const int jg = nb(g, q), j = order[jg - k * n_];
      // The pair list also holds pairs of its skin, beyond 2h: the pairs within 2h, as the kernels test it.
      double d[3] = {x(g, 0) - x(jg, 0), x(g, 1) - x(jg, 1), x(g, 2) - x(jg, 2)};
      if (boundary_ == Boundary::Periodic)
        periodic.minimum_image(d);
      else
        le.minimum_image(d);
      if (!(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut * cut)) continue;
      out[i].push_back(j);
      // A half list holds (i, j) once, except a pair of two row blocks, which sits in both rows.
      if (exact_.half && block_range_of(g, k, n_, m.blocks).contains(jg)) out[j].push_back(i);
    }
  }
  for (auto& row : out) std::sort(row.begin(), row.end());
  return out;
}

#define SPHSHEAR_ENSEMBLE(E) template class Ensemble<E>;
SPHSHEAR_FOR_EACH_EXECUTION_SPACE(SPHSHEAR_ENSEMBLE)
#undef SPHSHEAR_ENSEMBLE
#ifdef SPHSHEAR_HAS_DEVICE_EMULATION
template class Ensemble<Kokkos::Serial, EmulatedDeviceSpace>;
#ifdef KOKKOS_ENABLE_OPENMP
template class Ensemble<Kokkos::OpenMP, EmulatedDeviceSpaceOpenMP>;
#endif
#endif

}  // namespace sph

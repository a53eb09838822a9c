#include "engine/checkpoint.hpp"

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <unistd.h>

#include <fmt/format.h>

#include "io/file_safety.hpp"
#include "io/h5io.hpp"

namespace sph {

namespace {

const char* const kVectors[] = {"x", "v", "a", "x_ref", "x_filter"};

std::vector<double> MemberState::*vector_of(int k) {
  static std::vector<double> MemberState::*const members[] = {&MemberState::x, &MemberState::v, &MemberState::a,
                                                              &MemberState::x_ref, &MemberState::x_filter};
  return members[k];
}

const std::pair<const char*, std::int64_t MemberState::*> kCounters[] = {
    {"step", &MemberState::step},         {"build_step", &MemberState::build_step},
    {"builds", &MemberState::builds},     {"filter_step", &MemberState::filter_step},
    {"filters", &MemberState::filters},   {"row_blocks", &MemberState::row_blocks},
};

// The write of this process at which SPHSHEAR_TEST_KILL_IN_CHECKPOINT asks for a kill (0: none).
long kill_at_write() {
  const char* v = std::getenv("SPHSHEAR_TEST_KILL_IN_CHECKPOINT");
  return v ? std::strtol(v, nullptr, 10) : 0;
}

}  // namespace

std::string checkpoint_path(const std::string& run_file) { return run_file + ".checkpoint"; }

namespace {
std::string previous_path(const std::string& run_file) { return run_file + ".checkpoint.prev"; }
std::string new_path(const std::string& run_file) { return run_file + ".checkpoint.new"; }
}  // namespace

void write_checkpoint(const std::string& run_file, const CheckpointRecord& c) {
  static long writes = 0;
  const long kill_at = kill_at_write();
  ++writes;
  const std::string path = checkpoint_path(run_file), part = new_path(run_file), prev = previous_path(run_file);
  const std::size_t n = c.state.x.size() / 3;
  try {
    // A `.new` left by a process killed after writing it whole but before renaming it is the newest
    // checkpoint there is (read_checkpoints reads it, and a resumed run may have continued from it): it goes
    // into place first, as that process would have put it, so that the write below cannot take it away
    // before its own file is complete. An incomplete one is only removed.
    if (::access(part.c_str(), F_OK) == 0) {
      bool whole = false;
      try {
        whole = read_checkpoint(part, static_cast<std::int64_t>(n)).input_toml == c.input_toml;
      } catch (const std::exception&) {
        whole = false;
      }
      if (whole) {
        if (::access(path.c_str(), F_OK) == 0 && std::rename(path.c_str(), prev.c_str()) != 0)
          throw OutputError(fmt::format("cannot rename '{}' to '{}': {}", path, prev, std::strerror(errno)));
        rename_durably(part, path);
      }
    }
    // A new file under the name, not the old one truncated: a reader that has a left-over `.new` open (with
    // HDF5's lock on it) keeps its copy and does not stop this write.
    ::unlink(part.c_str());
    {
      const h5::File f = h5::File::create(part);
      f.write_attribute("schema", checkpoint_schema);
      f.write_attribute("input_toml", c.input_toml);
      f.write_attribute("run_created_utc", c.run_created_utc);
      f.write_attribute("code_version", c.code_version);
      f.write_attribute("execution_space", c.execution_space);
      f.write_attribute("written_utc", c.written_utc);
      f.write_attribute("timeseries_rows", c.timeseries_rows);
      f.write_attribute("structure_rows", c.structure_rows);
      f.write_attribute("n_particles", static_cast<std::int64_t>(n));
      f.write_attribute("dt", c.state.dt);
      for (const auto& [name, member] : kCounters) f.write_attribute(name, c.state.*member);
      if (c.state.reorders != 0) f.write_attribute("reorders", c.state.reorders);
      for (int k = 0; k < 5; ++k) {
        const std::vector<double>& v = c.state.*vector_of(k);
        if (v.size() != 3 * n)
          throw std::invalid_argument(fmt::format("checkpoint field {} holds {} values, expected {}", kVectors[k],
                                                  v.size(), 3 * n));
        f.write_dataset(kVectors[k], v, h5::Shape{n, 3});
        if (k == 2 && kill_at == writes) {
          f.flush();
          std::raise(SIGKILL);
        }
      }
      // The particles' order in memory (run.reorder), only when it is not the order of the start.
      if (!c.state.order.empty()) {
        if (c.state.order.size() != n)
          throw std::invalid_argument(fmt::format("checkpoint order holds {} entries, expected {}",
                                                  c.state.order.size(), n));
        const std::vector<std::int64_t> order(c.state.order.begin(), c.state.order.end());
        f.write_dataset("order", order, h5::Shape{n});
      }
    }  // closed before it is flushed to disk and renamed
    // On disk before anything is renamed: then the newest becomes the previous one (a kill or a power loss
    // right after leaves the new one complete under its own name: read_checkpoints finds it).
    {
      const int fd = ::open(part.c_str(), O_RDONLY | O_CLOEXEC);
      const bool synced = fd >= 0 && ::fsync(fd) == 0;
      if (fd >= 0) ::close(fd);
      if (!synced) throw OutputError(fmt::format("cannot flush '{}' to disk: {}", part, std::strerror(errno)));
    }
    if (::access(path.c_str(), F_OK) == 0 && std::rename(path.c_str(), prev.c_str()) != 0)
      throw OutputError(fmt::format("cannot rename '{}' to '{}': {}", path, prev, std::strerror(errno)));
    rename_durably(part, path);
  } catch (const OutputError&) {
    std::remove(part.c_str());
    throw;
  } catch (const std::exception& e) {
    std::remove(part.c_str());
    throw OutputError(fmt::format("cannot write the checkpoint '{}': {}", path, e.what()));
  }
}

CheckpointRecord read_checkpoint(const std::string& path, std::int64_t n_particles) {
  const h5::File f = h5::File::open(path);
  if (!f.has_attribute("schema") || f.read_attribute_string("schema") != checkpoint_schema)
    throw std::runtime_error(fmt::format("'{}' is not a {} file", path, checkpoint_schema));
  CheckpointRecord c;
  c.input_toml = f.read_attribute_string("input_toml");
  c.run_created_utc = f.read_attribute_string("run_created_utc");
  c.code_version = f.read_attribute_string("code_version");
  c.execution_space = f.read_attribute_string("execution_space");
  c.written_utc = f.read_attribute_string("written_utc");
  c.timeseries_rows = f.read_attribute_int64("timeseries_rows");
  c.structure_rows = f.read_attribute_int64("structure_rows");
  if (f.read_attribute_int64("n_particles") != n_particles)
    throw std::runtime_error(fmt::format("'{}' holds {} particles, the run has {}", path,
                                         f.read_attribute_int64("n_particles"), n_particles));
  c.state.dt = f.read_attribute_double("dt");
  for (const auto& [name, member] : kCounters) c.state.*member = f.read_attribute_int64(name);
  c.state.reorders = f.has_attribute("reorders") ? f.read_attribute_int64("reorders") : 0;
  const h5::Shape shape{static_cast<hsize_t>(n_particles), 3};
  for (int k = 0; k < 5; ++k) {
    const h5::Dataset d = f.open_dataset(kVectors[k]);
    if (d.shape() != shape)
      throw std::runtime_error(fmt::format("'{}': {} has shape {}, expected {}", path, kVectors[k],
                                           h5::describe(d.shape()), h5::describe(shape)));
    c.state.*vector_of(k) = d.read_doubles();
  }
  if (f.has_link("order")) {
    const h5::Dataset d = f.open_dataset("order");
    if (d.shape() != h5::Shape{static_cast<hsize_t>(n_particles)})
      throw std::runtime_error(fmt::format("'{}': order has shape {}, expected ({})", path, h5::describe(d.shape()),
                                           n_particles));
    std::vector<char> seen(static_cast<std::size_t>(n_particles), 0);
    for (const std::int64_t p : d.read_int64s()) {
      if (p < 0 || p >= n_particles || seen[static_cast<std::size_t>(p)])
        throw std::runtime_error(fmt::format("'{}': order is not a permutation of the particles", path));
      seen[static_cast<std::size_t>(p)] = 1;
      c.state.order.push_back(static_cast<int>(p));
    }
  }
  return c;
}

std::vector<CheckpointRecord> read_checkpoints(const std::string& run_file, std::int64_t n_particles,
                                               std::vector<std::string>* problems) {
  std::vector<CheckpointRecord> out;
  for (const std::string& path : {checkpoint_path(run_file), previous_path(run_file), new_path(run_file)}) {
    if (::access(path.c_str(), F_OK) != 0) continue;
    try {
      CheckpointRecord c = read_checkpoint(path, n_particles);
      bool seen = false;
      for (const CheckpointRecord& o : out) seen = seen || o.state.step == c.state.step;
      if (!seen) out.push_back(std::move(c));
    } catch (const std::exception& e) {
      if (problems) problems->push_back(e.what());
    }
  }
  std::sort(out.begin(), out.end(),
            [](const CheckpointRecord& a, const CheckpointRecord& b) { return a.state.step > b.state.step; });
  return out;
}

void remove_checkpoints(const std::string& run_file) {
  for (const std::string& path : {checkpoint_path(run_file), previous_path(run_file), new_path(run_file)})
    std::remove(path.c_str());
}

}  // namespace sph

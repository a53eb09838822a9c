// The engines of a sweep (study/sweep_engine.hpp): the children that run its jobs, started, and read while they
// run.
#include "study/sweep_engine.hpp"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <fcntl.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <fmt/format.h>

#include "engine/openmp_wait.hpp"

namespace sph {

std::vector<std::string> child_environment() {
  // The children's threads are unpinned (OMP_PROC_BIND=false), since several runs may share the cores. And
  // unless the user chose how OpenMP threads wait, a waiting thread spins 1000 times before it sleeps, not
  // libgomp's 300 000 (openmp_wait.hpp). The sphshear program already runs so, and its children inherit it;
  // this is for other programs that call run_sweep. With the default, the smoke tier of the paper's sweep took
  // 352 s beside one busy process, against 70 s with 1000 spins, and about 30 s alone either way.
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e)
    if (std::strncmp(*e, "OMP_PROC_BIND=", 14) != 0) env.emplace_back(*e);
  env.emplace_back("OMP_PROC_BIND=false");
  if (short_spin_waits_apply()) env.emplace_back(fmt::format("GOMP_SPINCOUNT={}", kShortSpinCount));
  return env;
}

namespace sweep_detail {

std::vector<Child> plan_children(const std::vector<Job>& jobs, bool ensemble) {
  std::vector<Child> children;
  if (ensemble) {
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      if (jobs[j].status != 0) continue;
      const Config& c = jobs[j].config;
      Child* group = nullptr;
      for (Child& ch : children) {
        const Config& o = jobs[ch.jobs[0]].config;
        if (o.particles.n_per_side == c.particles.n_per_side && o.particles.h_over_s == c.particles.h_over_s &&
            effective_neighbor_skin(o) == effective_neighbor_skin(c) && o.run.pair_list == c.run.pair_list)
          group = &ch;
      }
      if (!group) {
        children.emplace_back();
        group = &children.back();
      }
      group->jobs.push_back(j);
    }
  } else {
    for (std::size_t j = 0; j < jobs.size(); ++j)
      if (jobs[j].status == 0) {
        children.emplace_back();
        children.back().jobs.push_back(j);
      }
  }
  return children;
}

void start_child(Child& child, std::vector<Job>& jobs, const std::string& exe, int threads,
                 const std::vector<std::string>& extra) {
  std::vector<std::string> args = {exe, child.jobs.size() == 1 ? "run" : "ensemble"};
  for (std::size_t j : child.jobs) args.push_back(jobs[j].toml_path);
  // --resume: a run interrupted in an earlier start continues from its checkpoint (or starts, without one);
  // --overwrite: one that cannot (another input, a damaged file) replaces the file (the sweep's own).
  for (const char* a : {"--allow-long", "--resume", "--overwrite", "--progress", "lines"}) args.emplace_back(a);
  args.push_back(fmt::format("--kokkos-threads={}", threads));
  args.insert(args.end(), extra.begin(), extra.end());
  // Everything the child needs is built before fork(): after it, the child only calls what is safe in a copy
  // of a threaded process (dup2, open, close, execve, write).
  std::vector<std::string> env = child_environment();
  std::vector<char*> argv, envp;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (std::string& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string exec_failed = fmt::format("sphshear sweep: cannot execute {}: ", exe);
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error(fmt::format("pipe failed: {}", std::strerror(errno)));
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(fmt::format("fork failed: {}", std::strerror(errno)));
  if (pid == 0) {
    // If the sweep dies, however it dies (SIGKILL too), the kernel sends the child SIGTERM: it stops as on
    // SIGTERM, with its run file kept. A parent already gone before this line: stop at once.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(130);
    // Child: stderr into the pipe, stdout (the results tables) discarded.
    dup2(fds[1], STDERR_FILENO);
    close(fds[0]);
    close(fds[1]);
    const int devnull = open("/dev/null", O_WRONLY);
    if (devnull >= 0) dup2(devnull, STDOUT_FILENO);
    execve(exe.c_str(), argv.data(), envp.data());
    const char* why = std::strerror(errno);
    [[maybe_unused]] ssize_t w = write(STDERR_FILENO, exec_failed.data(), exec_failed.size());
    w = write(STDERR_FILENO, why, std::strlen(why));
    w = write(STDERR_FILENO, "\n", 1);
    _exit(127);
  }
  close(fds[1]);
  fcntl(fds[0], F_SETFL, fcntl(fds[0], F_GETFL) | O_NONBLOCK);
  child.pid = pid;
  child.err_fd = fds[0];
  child.running = true;
  for (std::size_t j : child.jobs) jobs[j].status = 1;
}

std::vector<int> drain(Child& child, std::vector<Job>& jobs) {
  std::vector<int> finished;
  char buf[4096];
  for (;;) {
    const ssize_t n = read(child.err_fd, buf, sizeof buf);
    if (n <= 0) break;
    child.err_buffer.append(buf, static_cast<std::size_t>(n));
  }
  std::size_t pos;
  while ((pos = child.err_buffer.find('\n')) != std::string::npos) {
    const std::string line = child.err_buffer.substr(0, pos);
    child.err_buffer.erase(0, pos + 1);
    long long k = 0, total = 0;
    int member = 0;
    if (std::sscanf(line.c_str(), "[sphshear] step %lld/%lld", &k, &total) == 2 && child.jobs.size() == 1)
      jobs[child.jobs[0]].steps_done = k;
    if (std::sscanf(line.c_str(), "[sphshear] ensemble steps %lld/%lld", &k, &total) == 2 && child.jobs.size() > 1) {
      // Shared out over the members still running, for the sweep's step count.
      std::vector<std::size_t> live;
      for (std::size_t j : child.jobs)
        if (jobs[j].status == 1) live.push_back(j);
      std::int64_t rest = k;
      for (std::size_t j : child.jobs)
        if (jobs[j].status != 1) rest -= jobs[j].config.shear.shear_rate > 0 ? derive(jobs[j].config).n_steps : 0;
      for (std::size_t j : live) jobs[j].steps_done = live.empty() ? 0 : std::max<std::int64_t>(0, rest) / live.size();
    }
    // sscanf counts %d as matched even when the text after it differs: %n marks a full match.
    int end = 0;
    if (std::sscanf(line.c_str(), "[sphshear] member %d complete%n", &member, &end) == 1 && end > 0 && member >= 0 &&
        member < static_cast<int>(child.jobs.size()))
      finished.push_back(member);
    end = 0;
    if (std::sscanf(line.c_str(), "[sphshear] member %d failed%n", &member, &end) == 1 && end > 0 && member >= 0 &&
        member < static_cast<int>(child.jobs.size()))
      jobs[child.jobs[member]].message = line;
    if (line.find("WARNING") == std::string::npos && line.find("OMP_P") == std::string::npos &&
        line.find("For ") == std::string::npos && line.find("In general") == std::string::npos)
      child.last_lines = line;
  }
  return finished;
}

}  // namespace sweep_detail

}  // namespace sph

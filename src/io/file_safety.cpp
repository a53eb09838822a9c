#include "io/file_safety.hpp"
#include "io/run_file_layout.hpp"

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>
#include <hdf5.h>

#include "io/h5io.hpp"

namespace sph {

namespace {

std::string errno_text() { return std::strerror(errno); }

std::string directory_of(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// "pid 1234 on host, since 2026-12-18T11:00:00Z: sphshear run x.toml" for the lock file.
std::string holder_line() {
  char host[256] = "?";
  gethostname(host, sizeof host - 1);
  std::string cmd;
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  char c;
  while (in.get(c) && cmd.size() < 300) cmd += c == '\0' ? ' ' : c;
  while (!cmd.empty() && cmd.back() == ' ') cmd.pop_back();
  char when[32] = "";
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return fmt::format("pid {} on {}, since {}: {}", static_cast<long>(getpid()), host, when, cmd);
}

std::string read_holder(int fd) {
  char buf[512];
  const ssize_t n = pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return "another process (it has not written its name yet)";
  std::string s(buf, static_cast<std::size_t>(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s;
}

std::string first_line(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

}  // namespace

OutputLock::OutputLock(const std::string& target, const std::string& what) : path_(target + ".lock") {
  for (int attempt = 0; attempt < 100; ++attempt) {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0)
      throw OutputError(fmt::format("cannot create the lock file '{}' of {} '{}': {} (does the directory '{}' exist "
                                    "and is it writable?)",
                                    path_, what, target, errno_text(), directory_of(target)));
    if (flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      const std::string holder = read_holder(fd_);
      ::close(fd_);
      fd_ = -1;
      if (err == EWOULDBLOCK)
        throw OutputError(fmt::format("{} '{}' is in use by {} (lock file '{}'): wait for it to end, or choose "
                                      "another output",
                                      what, target, holder, path_));
      throw OutputError(fmt::format("cannot lock '{}': {}", path_, std::strerror(err)));
    }
    // The holder before us may have removed the file between our open and our flock: then the lock we hold
    // is on a file nobody else sees, and we start again.
    struct stat a {}, b {};
    if (fstat(fd_, &a) == 0 && ::stat(path_.c_str(), &b) == 0 && a.st_dev == b.st_dev && a.st_ino == b.st_ino) {
      const std::string line = holder_line() + "\n";
      if (ftruncate(fd_, 0) != 0 || pwrite(fd_, line.data(), line.size(), 0) != static_cast<ssize_t>(line.size())) {
        // The lock holds without the name; the next one's message says "another process".
      }
      return;
    }
    ::close(fd_);
    fd_ = -1;
  }
  throw OutputError(fmt::format("cannot take the lock file '{}': it keeps being replaced", path_));
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  ::unlink(path_.c_str());
  ::close(fd_);
}

bool same_file(const std::string& a, const std::string& b) {
  struct stat x {}, y {};
  if (::stat(a.c_str(), &x) != 0 || ::stat(b.c_str(), &y) != 0) return false;
  return x.st_dev == y.st_dev && x.st_ino == y.st_ino;
}

bool held_open_elsewhere(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);  // releases our lock, if we got it
  return held;
}

std::string hdf5_schema_of(const std::string& path) {
  h5::silence_errors();
  if (H5Fis_hdf5(path.c_str()) <= 0) return "";
  try {
    const h5::File f = h5::File::open(path);
    if (!f.has_attribute("schema")) return "";
    return f.read_attribute_string("schema");
  } catch (const std::exception&) {
    return "";
  }
}

void check_output(const std::string& path, const std::string& key, bool overwrite, const std::string& schema,
                  const std::vector<std::string>& inputs, const std::string& text_header) {
  for (const std::string& in : inputs)
    if (same_file(path, in))
      throw OutputError(fmt::format("{} = '{}' is the input file '{}': refusing to write over it", key, path, in));
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    struct stat dir {};
    const std::string d = directory_of(path);
    if (::stat(d.c_str(), &dir) != 0 || !S_ISDIR(dir.st_mode))
      throw OutputError(fmt::format("{} = '{}': the directory '{}' does not exist", key, path, d));
    if (::access(d.c_str(), W_OK) != 0)
      throw OutputError(fmt::format("{} = '{}': the directory '{}' is not writable", key, path, d));
    return;
  }
  if (!S_ISREG(st.st_mode))
    throw OutputError(fmt::format("{} = '{}' exists and is not a regular file: refusing to write over it", key, path));
  if (held_open_elsewhere(path))
    throw OutputError(fmt::format("{} = '{}' is open in another process (it holds the file's lock): close it there "
                                  "first, or choose another {}",
                                  key, path, key));
  const std::string found = hdf5_schema_of(path);
  const bool ours = schema.empty() ? (!text_header.empty() && first_line(path).rfind(text_header, 0) == 0)
                                   : found == schema;
  const std::string kind = !found.empty()     ? fmt::format("an HDF5 file of schema \"{}\"", found)
                           : H5Fis_hdf5(path.c_str()) > 0 ? std::string("an HDF5 file of no sphshear schema")
                                                           : std::string("not a file this command writes");
  if (!ours)
    throw OutputError(fmt::format("{} = '{}' exists and is {}: refusing to write over it (choose another {})", key,
                                  path, kind, key));
  if (!overwrite)
    throw OutputError(fmt::format("{} = '{}' exists ({}): pass --overwrite to replace it{}, or choose another {}", key,
                                  path, kind, schema == run_file_schema ? ", --resume to continue it" : "", key));
}

void rename_durably(const std::string& from, const std::string& to) {
  const int fd = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || fsync(fd) != 0) {
    const std::string e = errno_text();
    if (fd >= 0) ::close(fd);
    throw OutputError(fmt::format("cannot flush '{}' to disk: {}", from, e));
  }
  ::close(fd);
  if (std::rename(from.c_str(), to.c_str()) != 0)
    throw OutputError(fmt::format("cannot rename '{}' to '{}': {}", from, to, errno_text()));
  const int dir = ::open(directory_of(to).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    fsync(dir);
    ::close(dir);
  }
}

void write_text_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = fmt::format("{}.tmp-{}", path, static_cast<long>(getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError(fmt::format("cannot create '{}': {}", tmp, errno_text()));
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string e = errno_text();
      ::close(fd);
      ::unlink(tmp.c_str());
      throw OutputError(fmt::format("cannot write '{}': {}", tmp, e));
    }
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  try {
    rename_durably(tmp, path);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
}

}  // namespace sph

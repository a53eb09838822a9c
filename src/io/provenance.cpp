#include "io/provenance.hpp"

#include <unistd.h>

#include <ctime>
#include <fstream>
#include <iterator>

#include "sphshear_git.hpp"

namespace sph {

namespace {

std::string shell_quoted(const std::string& arg) {
  if (!arg.empty() && arg.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                                            "-_./=:,+@%") == std::string::npos)
    return arg;
  std::string out = "'";
  for (const char c : arg) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string git_commit() { return SPHSHEAR_GIT_COMMIT; }

std::string command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (raw.empty()) return "unknown";
  std::string out, arg;
  for (const char c : raw) {
    if (c == '\0') {
      out += (out.empty() ? "" : " ") + shell_quoted(arg);
      arg.clear();
    } else {
      arg += c;
    }
  }
  if (!arg.empty()) out += (out.empty() ? "" : " ") + shell_quoted(arg);
  return out;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0 || buf[0] == '\0') return "unknown";
  return buf;
}

std::string process_started_utc() {
  static const std::string started = utc_now();
  return started;
}

std::vector<std::pair<std::string, std::string>> provenance_attributes() {
  return {{"git_commit", git_commit()},
          {"command_line", command_line()},
          {"host", host_name()},
          {"started_utc", process_started_utc()}};
}

}  // namespace sph

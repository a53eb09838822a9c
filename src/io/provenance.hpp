// Where a file came from (docs/hdf5-schema.md, "Root attributes"): the commit of the sources, the command
// line, the host and the times, written as root attributes of run, sweep and analysis files. No Kokkos
// header: the host-only sources (CMakeLists.txt) include it.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace sph {

// ISO 8601 UTC time, e.g. 2026-12-13T01:29:55Z.
std::string utc_now();

// The commit of the sources the program was built from (40 hex digits, "-dirty" when tracked files differed
// from it), or "unknown" when it was built outside a git checkout.
std::string git_commit();
// The command line of this process (/proc/self/cmdline), its arguments quoted for a POSIX shell where they
// need it; "unknown" where it cannot be read.
std::string command_line();
// gethostname(), or "unknown".
std::string host_name();
// The time this process started its work (the first call of any function here, which main makes first),
// ISO 8601 UTC.
std::string process_started_utc();

// The provenance attributes of a file: git_commit, command_line, host, started_utc (as name, value).
std::vector<std::pair<std::string, std::string>> provenance_attributes();

}  // namespace sph

// The names in the HDF5 run file's layout (docs/hdf5-schema.md) that code besides the run file's own needs:
// its schema (the root attribute "schema") and the names of its snapshot groups. Apart from io/run_file.hpp,
// which includes it, so that the XDMF sidecar (xdmf.cpp, which run_file.cpp writes) and file_safety.cpp name
// run files without depending on the run file's code.
#pragma once

#include <cstdint>
#include <string>

namespace sph {

inline constexpr const char* run_file_schema = "sphshear-run/1";

// Name of a snapshot group below /snapshots: the step as 10 digits, zero padded ("0000012345"), so that name
// order is step order. Throws std::invalid_argument outside 0 <= step <= 9999999999.
std::string snapshot_name(std::int64_t step);

}  // namespace sph

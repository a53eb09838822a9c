// The XDMF sidecar of a run file (docs/hdf5-schema.md, "Opening a run in ParaView"): a small XML file beside
// RUN.h5 that describes its snapshots as a temporal collection of point clouds, so that ParaView, VisIt and
// meshio read the particles, their fields and the Lees–Edwards offset straight from the HDF5 file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sph {

// The first line of every sidecar sphshear writes after the XML declaration: a file at the sidecar's path
// that lacks it is not replaced.
inline constexpr const char* xdmf_marker = "<!-- sphshear xdmf sidecar";

// What the sidecar says about one snapshot.
struct XdmfSnapshot {
  std::int64_t step = 0;
  double time = 0.0, strain = 0.0, lees_edwards_offset = 0.0;
};

// What the sidecar describes: the run file it points to (by name, relative to the sidecar's directory) and
// its snapshots in step order.
struct XdmfRun {
  std::string h5_name;
  std::int64_t n_particles = 0;
  double L = 0.0, shear_rate = 0.0;
  // The run file has /particle_index (files written before it existed lack it): the vertices' connectivity
  // is then read from it, otherwise it is written into the sidecar.
  bool has_particle_index = false;
  std::vector<XdmfSnapshot> snapshots;
};

// RUN.h5 (or .hdf5, .he5) -> RUN.xdmf; any other name gets ".xdmf" appended.
std::string xdmf_sidecar_path(const std::string& run_path);

// The XDMF 3 document. Each snapshot is a Uniform grid (Polyvertex topology, one vertex per particle) at its
// time, with the node attributes velocity, acceleration (vectors), density and pressure (scalars) read from
// /snapshots/<step>, and the field data step, strain, lees_edwards_offset, L, shear_rate and the three stress
// tensors of the snapshot. The field data sit in one Information block and are placed into each grid by
// XInclude, which ParaView resolves and meshio's time-series reader (which accepts only Node and Cell
// attributes) skips.
std::string xdmf_document(const XdmfRun& run);

// Throws OutputError when `xdmf_path` exists and is not a sidecar that sphshear wrote (it does not begin with
// xdmf_marker) or is not a regular file: such a file is never replaced.
void check_xdmf_sidecar(const std::string& xdmf_path);

// check_xdmf_sidecar, then writes the document beside its place and renames it into it.
void write_xdmf_sidecar(const std::string& xdmf_path, const XdmfRun& run);

// What a run file holds for its sidecar (std::runtime_error if it cannot be read). `h5_name` is the file's
// name relative to the directory of `xdmf_path`.
XdmfRun read_xdmf_run(const std::string& run_path, const std::string& xdmf_path);

}  // namespace sph

#include "io/xdmf.hpp"

#include <sys/stat.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <fmt/format.h>

#include "io/file_safety.hpp"
#include "io/h5io.hpp"
#include "io/run_file_layout.hpp"

namespace sph {

namespace {

// Text of an XML attribute value or element.
std::string escaped(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// A number as the shortest text that reads back as the same double.
std::string num(double x) { return fmt::format("{}", x); }

// An HDF data item: `dims` of float64 (or int64) at `path` inside the run file.
std::string hdf_item(const XdmfRun& run, const std::string& dims, const std::string& path, bool integer = false) {
  return fmt::format("<DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"8\" Format=\"HDF\">{}:{}</DataItem>",
                     dims, integer ? "Int" : "Float", escaped(run.h5_name), path);
}

std::string xml_item(const std::string& dims, const std::string& values, bool integer = false) {
  return fmt::format("<DataItem Dimensions=\"{}\" NumberType=\"{}\" Precision=\"8\" Format=\"XML\">{}</DataItem>",
                     dims, integer ? "Int" : "Float", values);
}

}  // namespace

std::string xdmf_sidecar_path(const std::string& run_path) {
  for (const char* ext : {".h5", ".hdf5", ".he5"}) {
    const std::string e(ext);
    if (run_path.size() > e.size() && run_path.compare(run_path.size() - e.size(), e.size(), e) == 0)
      return run_path.substr(0, run_path.size() - e.size()) + ".xdmf";
  }
  return run_path + ".xdmf";
}

std::string xdmf_document(const XdmfRun& run) {
  if (run.snapshots.empty()) throw std::invalid_argument("an XDMF sidecar needs at least one snapshot");
  const std::string n = std::to_string(run.n_particles);
  std::string x;
  x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x += std::string(xdmf_marker) + " of " + escaped(run.h5_name) + " (" + run_file_schema +
       "): written by sphshear, rewritten by `sphshear xdmf` -->\n";
  x += "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n";
  x += "  <Domain>\n";
  x += "    <Grid Name=\"snapshots\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const std::string first = snapshot_name(run.snapshots.front().step);
  for (std::size_t k = 0; k < run.snapshots.size(); ++k) {
    const XdmfSnapshot& s = run.snapshots[k];
    const std::string name = snapshot_name(s.step);
    const std::string group = "/snapshots/" + name;
    x += fmt::format("      <Grid Name=\"{}\" GridType=\"Uniform\">\n", name);
    x += fmt::format("        <Time Value=\"{}\"/>\n", num(s.time));
    if (k == 0) {
      // One vertex per particle; the connectivity 0 .. N-1 once, included by the later grids.
      x += fmt::format("        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\">\n",
                       n);
      if (run.has_particle_index) {
        x += "          " + hdf_item(run, n, "/particle_index", true) + "\n";
      } else {
        std::string ids;
        ids.reserve(static_cast<std::size_t>(run.n_particles) * 7);
        for (std::int64_t i = 0; i < run.n_particles; ++i) {
          if (i > 0) ids += (i % 20 == 0) ? "\n" : " ";
          ids += std::to_string(i);
        }
        x += "          " + xml_item(n, ids, true) + "\n";
      }
      x += "        </Topology>\n";
    } else {
      x += fmt::format(
          "        <xi:include xpointer=\"xpointer(//Grid[@Name=&quot;{}&quot;]/Topology)\"/>\n", first);
    }
    x += "        <Geometry GeometryType=\"XYZ\">\n";
    x += "          " + hdf_item(run, n + " 3", group + "/position") + "\n";
    x += "        </Geometry>\n";
    for (const char* v : {"velocity", "acceleration"}) {
      x += fmt::format("        <Attribute Name=\"{}\" AttributeType=\"Vector\" Center=\"Node\">\n", v);
      x += "          " + hdf_item(run, n + " 3", group + "/" + v) + "\n";
      x += "        </Attribute>\n";
    }
    for (const char* v : {"density", "pressure"}) {
      x += fmt::format("        <Attribute Name=\"{}\" AttributeType=\"Scalar\" Center=\"Node\">\n", v);
      x += "          " + hdf_item(run, n, group + "/" + v) + "\n";
      x += "        </Attribute>\n";
    }
    x += fmt::format(
        "        <xi:include xpointer=\"xpointer(//Information[@Name=&quot;field data {}&quot;]/Attribute)\"/>\n",
        name);
    x += "      </Grid>\n";
  }
  x += "    </Grid>\n";
  // The field data of each snapshot, included into its grid above.
  x += "    <Information Name=\"field data\" Value=\"the field data of each snapshot, included into its grid\">\n";
  for (const XdmfSnapshot& s : run.snapshots) {
    const std::string name = snapshot_name(s.step);
    x += fmt::format("      <Information Name=\"field data {}\" Value=\"step {}\">\n", name, s.step);
    auto scalar = [&](const char* what, const std::string& value, bool integer) {
      x += fmt::format("        <Attribute Name=\"{}\" AttributeType=\"Scalar\" Center=\"Grid\">", what);
      x += xml_item("1", value, integer) + "</Attribute>\n";
    };
    scalar("step", std::to_string(s.step), true);
    scalar("strain", num(s.strain), false);
    scalar("lees_edwards_offset", num(s.lees_edwards_offset), false);
    scalar("L", num(run.L), false);
    scalar("shear_rate", num(run.shear_rate), false);
    for (const char* t : {"stress_kinetic", "stress_potential", "stress_dissipative"}) {
      x += fmt::format("        <Attribute Name=\"{}\" AttributeType=\"Tensor\" Center=\"Grid\">", t);
      x += hdf_item(run, "3 3", "/snapshots/" + name + "/" + t) + "</Attribute>\n";
    }
    x += "      </Information>\n";
  }
  x += "    </Information>\n";
  x += "  </Domain>\n";
  x += "</Xdmf>\n";
  return x;
}

void check_xdmf_sidecar(const std::string& xdmf_path) {
  struct stat st {};
  if (::lstat(xdmf_path.c_str(), &st) != 0) return;  // absent
  if (!S_ISREG(st.st_mode))
    throw OutputError(fmt::format("'{}' exists and is not a regular file: the XDMF sidecar is not written over it",
                                  xdmf_path));
  std::ifstream in(xdmf_path);
  std::string line;
  std::getline(in, line);  // the XML declaration
  std::getline(in, line);
  if (line.rfind(xdmf_marker, 0) != 0)
    throw OutputError(fmt::format("'{}' exists and is not an XDMF sidecar written by sphshear: it is not replaced "
                                  "(move it away, or choose another output.file)",
                                  xdmf_path));
}

void write_xdmf_sidecar(const std::string& xdmf_path, const XdmfRun& run) {
  check_xdmf_sidecar(xdmf_path);
  write_text_atomically(xdmf_path, xdmf_document(run));
}

XdmfRun read_xdmf_run(const std::string& run_path, const std::string& xdmf_path) {
  namespace fs = std::filesystem;
  XdmfRun run;
  const fs::path dir = fs::absolute(fs::path(xdmf_path)).parent_path();
  run.h5_name = fs::absolute(fs::path(run_path)).lexically_relative(dir).generic_string();
  h5::silence_errors();
  const h5::File f = h5::File::open(run_path);
  const std::string schema = f.has_attribute("schema") ? f.read_attribute_string("schema") : std::string();
  if (schema != run_file_schema)
    throw std::runtime_error(fmt::format("'{}' is not a sphshear run file (schema '{}', expected '{}')", run_path,
                                         schema, run_file_schema));
  const h5::Group p = f.open_group("parameters");
  run.n_particles = p.read_attribute_int64("n_particles");
  run.L = p.read_attribute_double("L");
  run.shear_rate = p.read_attribute_double("shear_rate");
  run.has_particle_index = f.is_dataset("particle_index");
  const h5::Group snapshots = f.open_group("snapshots");
  for (const std::string& name : snapshots.link_names()) {  // name order is step order
    const h5::Group g = snapshots.open_group(name);
    XdmfSnapshot s;
    s.step = g.read_attribute_int64("step");
    s.time = g.read_attribute_double("time");
    s.strain = g.read_attribute_double("strain");
    s.lees_edwards_offset = g.read_attribute_double("lees_edwards_offset");
    run.snapshots.push_back(s);
  }
  if (run.snapshots.empty()) throw std::runtime_error(fmt::format("'{}' holds no snapshot", run_path));
  return run;
}

}  // namespace sph

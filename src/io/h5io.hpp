// A small RAII layer over the HDF5 C API (1.10 and later): handles that close themselves, HDF5 failures turned
// into std::runtime_error naming the object and the file, and helpers for the few shapes of data sphshear
// stores (scalar attributes, fixed-shape datasets, extendible datasets that grow by rows).
//
// Only the run-file and sweep-file code and the tests include this header; it exposes <hdf5.h>, so keep it out
// of public headers (run_file.hpp hides it behind a pointer to an implementation).
//
// HDF5's automatic error printing is switched off by File::create and File::open (the message goes into the
// exception instead). With a thread-safe HDF5 that switch is per thread: do the I/O on the opening thread.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

namespace sph::h5 {

using Shape = std::vector<hsize_t>;  // dimensions, slowest first; empty = scalar

// Element types of numeric data. Files store them as IEEE float64 / signed int64, little endian.
enum class Numeric { Float64, Int64 };
// How a string attribute is stored; both are UTF-8. Variable-length strings read back as `str` in h5py.
enum class StringKind { Variable, Fixed };

// What an attribute or dataset holds, as far as validation needs to know.
struct TypeInfo {
  enum Class { Float, Integer, String, Other } cls = Other;
  std::size_t size = 0;  // bytes per element (for a variable-length string: the size of the pointer)
  bool is_signed = false;
  bool variable_string = false;
};
// "float64", "int64", "uint32", "string", ... for messages.
std::string describe(const TypeInfo& type);
// "(3, 3)", "(0)", "scalar".
std::string describe(const Shape& shape);

// Switches HDF5's automatic printing of error stacks off for the calling thread (idempotent).
void silence_errors();

// Owns one HDF5 identifier and closes it with the matching H5?close. Move-only.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() { reset(); }
  Handle(Handle&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& other) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t id() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now (errors on close are ignored: destructors must not throw).
  void reset() noexcept;

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// A file, group or dataset: something that carries attributes.
class Object : public Handle {
 public:
  using Handle::Handle;
  // Path of the object inside its file ("/", "/timeseries/step").
  std::string path() const;
  // Name of the file the object lives in.
  std::string file_name() const;

  bool has_attribute(const std::string& name) const;
  std::vector<std::string> attribute_names() const;  // in name order
  // Scalar attributes; an existing attribute of the same name is replaced.
  void write_attribute(const std::string& name, double value) const;
  void write_attribute(const std::string& name, std::int64_t value) const;
  void write_attribute(const std::string& name, const std::string& value,
                       StringKind kind = StringKind::Variable) const;
  void write_attribute(const std::string& name, const char* value,
                       StringKind kind = StringKind::Variable) const {
    write_attribute(name, std::string(value), kind);
  }
  // A float64 array attribute of the given shape (e.g. a covariance matrix, shape (n, n)); data holds the
  // product of `shape` elements, row-major. An existing attribute of the same name is replaced.
  void write_attribute(const std::string& name, const std::vector<double>& data, const Shape& shape) const;
  void delete_attribute(const std::string& name) const;

  TypeInfo attribute_type(const std::string& name) const;
  Shape attribute_shape(const std::string& name) const;
  // Read a scalar attribute, converting between numeric types as HDF5 does (an int64 reads as double).
  double read_attribute_double(const std::string& name) const;
  std::int64_t read_attribute_int64(const std::string& name) const;
  // A numeric attribute of any shape, row-major, converted to double (its shape: attribute_shape).
  std::vector<double> read_attribute_doubles(const std::string& name) const;
  // Variable- or fixed-length string of any character set.
  std::string read_attribute_string(const std::string& name) const;

 protected:
  // "attribute 'x' of '/group' in 'file.h5'" and similar, for messages.
  std::string where(const std::string& what) const;
};

class Dataset : public Object {
 public:
  using Object::Object;
  Shape shape() const;
  TypeInfo type() const;
  // The whole dataset, row-major, converted to the requested element type.
  std::vector<double> read_doubles() const;
  std::vector<std::int64_t> read_int64s() const;
  // Extends the first (unlimited) dimension by n_rows and writes them; `data` holds n_rows times the product
  // of the other dimensions, row-major. Only for datasets made by Group::create_extendible.
  void append_rows(const double* data, hsize_t n_rows) const;
  void append_rows(const std::int64_t* data, hsize_t n_rows) const;
  void append_rows(const std::vector<double>& data) const;
  void append_rows(const std::vector<std::int64_t>& data) const;
  // Sets the first (unlimited) dimension to n_rows: rows past it are dropped, new ones read as the fill value.
  void set_rows(hsize_t n_rows) const;

 private:
  void append_raw(const void* data, hid_t mem_type, hsize_t n_rows) const;
  hsize_t row_elements() const;  // product of all dimensions but the first
};

// A group (or a file, which acts as its root group): something that holds links.
class Group : public Object {
 public:
  using Object::Object;
  // True if every component of the relative or absolute path exists as a link ("a/b/c").
  bool has_link(const std::string& path) const;
  std::vector<std::string> link_names() const;  // direct members, in name order
  // True if `path` exists and is a group / a dataset.
  bool is_group(const std::string& path) const;
  bool is_dataset(const std::string& path) const;
  void delete_link(const std::string& path) const;

  Group create_group(const std::string& name) const;
  Group open_group(const std::string& name) const;
  Dataset open_dataset(const std::string& name) const;

  // Fixed-shape datasets; data holds the product of `shape` elements, row-major.
  Dataset write_dataset(const std::string& name, const double* data, const Shape& shape) const;
  Dataset write_dataset(const std::string& name, const std::int64_t* data, const Shape& shape) const;
  Dataset write_dataset(const std::string& name, const std::vector<double>& data, const Shape& shape) const;
  Dataset write_dataset(const std::string& name, const std::vector<std::int64_t>& data, const Shape& shape) const;
  // An empty chunked dataset of shape (0, row_shape...) whose first dimension is unlimited; chunk_rows rows
  // per chunk. Grow it with Dataset::append_rows.
  Dataset create_extendible(const std::string& name, Numeric type, const Shape& row_shape,
                            hsize_t chunk_rows = 256) const;

 private:
  Dataset write_raw(const std::string& name, const void* data, Numeric type, const Shape& shape,
                    std::size_t n_elements) const;
};

// Writes the string attribute `units` = unit_of(name) on every dataset below `g` (at any depth) that has none;
// `name` is the dataset's own name (the last component of its path).
void write_missing_units(const Group& g, std::string (*unit_of)(const std::string& name));

class File : public Group {
 public:
  using Group::Group;
  // Creates a file, replacing an existing one.
  static File create(const std::string& path);
  // Opens an existing file read-only or read-write.
  static File open(const std::string& path, bool writable = false);
  // Writes every buffer and the metadata to disk (H5Fflush, global scope).
  void flush() const;
};

}  // namespace sph::h5

// RAII layer over the HDF5 C API; see h5io.hpp.
#include "io/h5io.hpp"

#include <cstdlib>
#include <stdexcept>

namespace sph::h5 {

namespace {

// The most specific message on HDF5's error stack of this thread ("" if none); clears the stack.
std::string hdf5_message() {
  std::string message;
  auto take_first = [](unsigned n, const H5E_error2_t* err, void* out) -> herr_t {
    auto* text = static_cast<std::string*>(out);
    if (n == 0 && err != nullptr && err->desc != nullptr) *text = err->desc;
    return 0;
  };
  // Walking upward starts at the innermost (most specific) error.
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, take_first, &message);
  H5Eclear2(H5E_DEFAULT);
  return message;
}

[[noreturn]] void fail(const std::string& what) {
  const std::string detail = hdf5_message();
  throw std::runtime_error("HDF5: " + what + (detail.empty() ? "" : " (" + detail + ")"));
}

// Throws if an HDF5 call returned a negative identifier or status.
template <class T>
T check(T result, const std::string& what) {
  if (result < 0) fail(what);
  return result;
}

hid_t file_type(Numeric type) { return type == Numeric::Float64 ? H5T_IEEE_F64LE : H5T_STD_I64LE; }
hid_t memory_type(Numeric type) { return type == Numeric::Float64 ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT64; }

std::size_t element_count(const Shape& shape) {
  std::size_t n = 1;
  for (hsize_t d : shape) n *= static_cast<std::size_t>(d);
  return n;
}

// A dataspace: scalar for an empty shape, simple otherwise (maxdims optional).
Handle make_space(const Shape& shape, const Shape* maxdims = nullptr) {
  if (shape.empty()) return Handle(check(H5Screate(H5S_SCALAR), "cannot create a scalar dataspace"), H5Sclose);
  return Handle(check(H5Screate_simple(static_cast<int>(shape.size()), shape.data(),
                                       maxdims != nullptr ? maxdims->data() : nullptr),
                      "cannot create a dataspace of shape " + describe(shape)),
                H5Sclose);
}

Shape space_shape(hid_t space, const std::string& what) {
  const int rank = check(H5Sget_simple_extent_ndims(space), "cannot read the rank of " + what);
  Shape dims(static_cast<std::size_t>(rank));
  if (rank > 0) check(H5Sget_simple_extent_dims(space, dims.data(), nullptr), "cannot read the shape of " + what);
  return dims;
}

TypeInfo type_info(hid_t type) {
  TypeInfo info;
  info.size = H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_FLOAT:
      info.cls = TypeInfo::Float;
      info.is_signed = true;
      break;
    case H5T_INTEGER:
      info.cls = TypeInfo::Integer;
      info.is_signed = H5Tget_sign(type) == H5T_SGN_2;
      break;
    case H5T_STRING:
      info.cls = TypeInfo::String;
      info.variable_string = H5Tis_variable_str(type) > 0;
      break;
    default:
      info.cls = TypeInfo::Other;
  }
  return info;
}

// A UTF-8 C-string type, variable length or `size` bytes padded with NULs.
Handle string_type(StringKind kind, std::size_t size) {
  Handle type(check(H5Tcopy(H5T_C_S1), "cannot copy the string type"), H5Tclose);
  check(H5Tset_size(type.id(), kind == StringKind::Variable ? H5T_VARIABLE : (size > 0 ? size : 1)),
        "cannot size a string type");
  check(H5Tset_cset(type.id(), H5T_CSET_UTF8), "cannot set UTF-8 on a string type");
  if (kind == StringKind::Fixed) check(H5Tset_strpad(type.id(), H5T_STR_NULLPAD), "cannot set string padding");
  return type;
}

}  // namespace

std::string describe(const TypeInfo& type) {
  const std::string bits = std::to_string(8 * type.size);
  switch (type.cls) {
    case TypeInfo::Float: return "float" + bits;
    case TypeInfo::Integer: return (type.is_signed ? "int" : "uint") + bits;
    case TypeInfo::String: return type.variable_string ? "string (variable length)" : "string (fixed length)";
    default: return "non-numeric type";
  }
}

std::string describe(const Shape& shape) {
  if (shape.empty()) return "scalar";
  std::string text = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) text += (i > 0 ? ", " : "") + std::to_string(shape[i]);
  return text + ")";
}

void silence_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

// ---- Handle -------------------------------------------------------------------------------------------

Handle& Handle::operator=(Handle&& other) noexcept {
  if (this != &other) {
    reset();
    id_ = other.id_;
    closer_ = other.closer_;
    other.id_ = H5I_INVALID_HID;
  }
  return *this;
}

void Handle::reset() noexcept {
  if (id_ >= 0 && closer_ != nullptr) {
    if (closer_(id_) < 0) H5Eclear2(H5E_DEFAULT);
  }
  id_ = H5I_INVALID_HID;
}

// ---- Object -------------------------------------------------------------------------------------------

std::string Object::path() const {
  const ssize_t n = H5Iget_name(id(), nullptr, 0);
  if (n <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return "?";
  }
  std::string name(static_cast<std::size_t>(n) + 1, '\0');
  H5Iget_name(id(), name.data(), name.size());
  name.resize(static_cast<std::size_t>(n));
  return name;
}

std::string Object::file_name() const {
  const ssize_t n = H5Fget_name(id(), nullptr, 0);
  if (n <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return "?";
  }
  std::string name(static_cast<std::size_t>(n) + 1, '\0');
  H5Fget_name(id(), name.data(), name.size());
  name.resize(static_cast<std::size_t>(n));
  return name;
}

std::string Object::where(const std::string& what) const {
  return what + " of '" + path() + "' in '" + file_name() + "'";
}

bool Object::has_attribute(const std::string& name) const {
  return check(H5Aexists(id(), name.c_str()), where("cannot look up attribute '" + name + "'")) > 0;
}

std::vector<std::string> Object::attribute_names() const {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5A_info_t*, void* out) -> herr_t {
    static_cast<std::vector<std::string>*>(out)->emplace_back(name);
    return 0;
  };
  check(H5Aiterate2(id(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names),
        where("cannot list the attributes"));
  return names;
}

void Object::delete_attribute(const std::string& name) const {
  check(H5Adelete(id(), name.c_str()), where("cannot delete attribute '" + name + "'"));
}

namespace {
// Creates (replacing) a scalar attribute of the given file type on `obj` and writes one value.
void write_scalar(const Object& obj, const std::string& name, hid_t ftype, hid_t mtype, const void* value,
                  const std::string& where) {
  if (obj.has_attribute(name)) obj.delete_attribute(name);
  Handle space = make_space({});
  Handle attr(check(H5Acreate2(obj.id(), name.c_str(), ftype, space.id(), H5P_DEFAULT, H5P_DEFAULT),
                    "cannot create " + where),
              H5Aclose);
  check(H5Awrite(attr.id(), mtype, value), "cannot write " + where);
}
}  // namespace

void Object::write_attribute(const std::string& name, double value) const {
  write_scalar(*this, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value, where("attribute '" + name + "'"));
}

void Object::write_attribute(const std::string& name, std::int64_t value) const {
  write_scalar(*this, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &value, where("attribute '" + name + "'"));
}

void Object::write_attribute(const std::string& name, const std::vector<double>& data, const Shape& shape) const {
  const std::string what = where("attribute '" + name + "'");
  if (data.size() != element_count(shape))
    throw std::invalid_argument("HDF5: " + std::to_string(data.size()) + " values do not fill shape " +
                                describe(shape) + " of " + what);
  if (has_attribute(name)) delete_attribute(name);
  Handle space = make_space(shape);
  Handle attr(check(H5Acreate2(id(), name.c_str(), H5T_IEEE_F64LE, space.id(), H5P_DEFAULT, H5P_DEFAULT),
                    "cannot create " + what),
              H5Aclose);
  if (!data.empty()) check(H5Awrite(attr.id(), H5T_NATIVE_DOUBLE, data.data()), "cannot write " + what);
}

void Object::write_attribute(const std::string& name, const std::string& value, StringKind kind) const {
  const std::string what = where("attribute '" + name + "'");
  if (value.find('\0') != std::string::npos) throw std::invalid_argument("HDF5: NUL character in " + what);
  Handle type = string_type(kind, value.size());
  if (kind == StringKind::Variable) {
    const char* text = value.c_str();  // a variable-length string is written through a char* in memory
    write_scalar(*this, name, type.id(), type.id(), &text, what);
  } else {
    // Fixed length: exactly the bytes, NUL-padded (one NUL for the empty string).
    std::string padded = value.empty() ? std::string(1, '\0') : value;
    write_scalar(*this, name, type.id(), type.id(), padded.data(), what);
  }
}

namespace {
Handle open_attribute(const Object& obj, const std::string& name, const std::string& where) {
  return Handle(check(H5Aopen(obj.id(), name.c_str(), H5P_DEFAULT), "cannot open " + where), H5Aclose);
}

template <class T>
T read_scalar(const Object& obj, const std::string& name, hid_t mtype, const std::string& where) {
  Handle attr = open_attribute(obj, name, where);
  Handle space(check(H5Aget_space(attr.id()), "cannot get the dataspace of " + where), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.id());
  if (n != 1) throw std::runtime_error("HDF5: " + where + " holds " + std::to_string(n) + " values, expected 1");
  T value{};
  check(H5Aread(attr.id(), mtype, &value), "cannot read " + where);
  return value;
}
}  // namespace

TypeInfo Object::attribute_type(const std::string& name) const {
  const std::string what = where("attribute '" + name + "'");
  Handle attr = open_attribute(*this, name, what);
  Handle type(check(H5Aget_type(attr.id()), "cannot get the type of " + what), H5Tclose);
  return type_info(type.id());
}

Shape Object::attribute_shape(const std::string& name) const {
  const std::string what = where("attribute '" + name + "'");
  Handle attr = open_attribute(*this, name, what);
  Handle space(check(H5Aget_space(attr.id()), "cannot get the dataspace of " + what), H5Sclose);
  return space_shape(space.id(), what);
}

double Object::read_attribute_double(const std::string& name) const {
  return read_scalar<double>(*this, name, H5T_NATIVE_DOUBLE, where("attribute '" + name + "'"));
}

std::int64_t Object::read_attribute_int64(const std::string& name) const {
  return read_scalar<std::int64_t>(*this, name, H5T_NATIVE_INT64, where("attribute '" + name + "'"));
}

namespace {

// The number of values a read of `n` values from object `obj` may allocate. A damaged file can claim a
// dataspace of terabytes (the fuzz target found one of 67 GB); the values must fit in the file, with room to
// spare (sphshear's files do not compress their data).
std::size_t readable_count(hid_t obj, hsize_t n, const std::string& what) {
  hsize_t size = 0;
  const hid_t file = H5Iget_file_id(obj);
  if (file >= 0) {
    if (H5Fget_filesize(file, &size) < 0) size = 0;
    H5Fclose(file);
  }
  if (size > 0 && 8.0 * static_cast<double>(n) > 16.0 * static_cast<double>(size) + 1048576.0)
    throw std::runtime_error("HDF5: " + what + " claims " + std::to_string(n) + " values, more than the " +
                             std::to_string(size) + "-byte file can hold (a damaged file)");
  return static_cast<std::size_t>(n);
}

}  // namespace

std::vector<double> Object::read_attribute_doubles(const std::string& name) const {
  const std::string what = where("attribute '" + name + "'");
  Handle attr = open_attribute(*this, name, what);
  Handle ftype(check(H5Aget_type(attr.id()), "cannot get the type of " + what), H5Tclose);
  const H5T_class_t cls = H5Tget_class(ftype.id());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) throw std::runtime_error("HDF5: " + what + " is not numeric");
  Handle space(check(H5Aget_space(attr.id()), "cannot get the dataspace of " + what), H5Sclose);
  const hssize_t n = check(H5Sget_simple_extent_npoints(space.id()), "cannot count the values of " + what);
  std::vector<double> data(n > 0 ? readable_count(attr.id(), static_cast<hsize_t>(n), what) : 0);
  if (n > 0) check(H5Aread(attr.id(), H5T_NATIVE_DOUBLE, data.data()), "cannot read " + what);
  return data;
}

std::string Object::read_attribute_string(const std::string& name) const {
  const std::string what = where("attribute '" + name + "'");
  Handle attr = open_attribute(*this, name, what);
  Handle ftype(check(H5Aget_type(attr.id()), "cannot get the type of " + what), H5Tclose);
  if (H5Tget_class(ftype.id()) != H5T_STRING) throw std::runtime_error("HDF5: " + what + " is not a string");
  Handle space(check(H5Aget_space(attr.id()), "cannot get the dataspace of " + what), H5Sclose);
  if (H5Sget_simple_extent_npoints(space.id()) != 1)
    throw std::runtime_error("HDF5: " + what + " is not a single string");

  if (H5Tis_variable_str(ftype.id()) > 0) {
    // HDF5 allocates the text; it is released with H5free_memory.
    Handle mtype(check(H5Tcopy(H5T_C_S1), "cannot copy the string type"), H5Tclose);
    check(H5Tset_size(mtype.id(), H5T_VARIABLE), "cannot size a string type");
    check(H5Tset_cset(mtype.id(), H5Tget_cset(ftype.id())), "cannot set a character set");
    char* text = nullptr;
    check(H5Aread(attr.id(), mtype.id(), &text), "cannot read " + what);
    std::string value = text != nullptr ? std::string(text) : std::string();
    H5free_memory(text);
    return value;
  }
  // Fixed length: read the raw bytes, then cut at the first NUL (NULTERM / NULLPAD) or trailing spaces.
  const std::size_t size = H5Tget_size(ftype.id());
  std::string value(size, '\0');
  check(H5Aread(attr.id(), ftype.id(), value.data()), "cannot read " + what);
  const std::size_t nul = value.find('\0');
  if (nul != std::string::npos) value.resize(nul);
  if (H5Tget_strpad(ftype.id()) == H5T_STR_SPACEPAD) {
    const std::size_t last = value.find_last_not_of(' ');
    value.resize(last == std::string::npos ? 0 : last + 1);
  }
  return value;
}

// ---- Dataset ------------------------------------------------------------------------------------------

Shape Dataset::shape() const {
  Handle space(check(H5Dget_space(id()), where("cannot get the dataspace")), H5Sclose);
  return space_shape(space.id(), where("dataset"));
}

TypeInfo Dataset::type() const {
  Handle type(check(H5Dget_type(id()), where("cannot get the type")), H5Tclose);
  return type_info(type.id());
}

std::vector<double> Dataset::read_doubles() const {
  std::vector<double> data(readable_count(id(), element_count(shape()), where("dataset")));
  if (!data.empty()) check(H5Dread(id(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()),
                           where("cannot read the data"));
  return data;
}

std::vector<std::int64_t> Dataset::read_int64s() const {
  std::vector<std::int64_t> data(readable_count(id(), element_count(shape()), where("dataset")));
  if (!data.empty()) check(H5Dread(id(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()),
                           where("cannot read the data"));
  return data;
}

hsize_t Dataset::row_elements() const {
  const Shape dims = shape();
  if (dims.empty()) throw std::runtime_error("HDF5: " + where("rows cannot be appended to the scalar dataset"));
  hsize_t n = 1;
  for (std::size_t i = 1; i < dims.size(); ++i) n *= dims[i];
  return n;
}

void Dataset::append_raw(const void* data, hid_t mem_type, hsize_t n_rows) const {
  if (n_rows == 0) return;
  Shape dims = shape();
  if (dims.empty()) throw std::runtime_error("HDF5: " + where("rows cannot be appended to the scalar dataset"));
  const hsize_t old_rows = dims[0];
  dims[0] = old_rows + n_rows;
  check(H5Dset_extent(id(), dims.data()), where("cannot extend the dataset"));

  // Select the new rows in the file and write a block of the same shape from memory.
  Handle file_space(check(H5Dget_space(id()), where("cannot get the dataspace")), H5Sclose);
  Shape start(dims.size(), 0), count = dims;
  start[0] = old_rows;
  count[0] = n_rows;
  check(H5Sselect_hyperslab(file_space.id(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
        where("cannot select the new rows"));
  Handle mem_space = make_space(count);
  check(H5Dwrite(id(), mem_type, mem_space.id(), file_space.id(), H5P_DEFAULT, data), where("cannot append rows"));
}

void Dataset::set_rows(hsize_t n_rows) const {
  Shape dims = shape();
  if (dims.empty()) throw std::runtime_error("HDF5: " + where("a scalar dataset has no rows to set"));
  dims[0] = n_rows;
  check(H5Dset_extent(id(), dims.data()), where("cannot set the rows of the dataset"));
}

void Dataset::append_rows(const double* data, hsize_t n_rows) const { append_raw(data, H5T_NATIVE_DOUBLE, n_rows); }

void Dataset::append_rows(const std::int64_t* data, hsize_t n_rows) const {
  append_raw(data, H5T_NATIVE_INT64, n_rows);
}

namespace {
template <class T>
hsize_t rows_of(const std::vector<T>& data, hsize_t row_elements, const std::string& where) {
  if (row_elements == 0 || data.size() % row_elements != 0)
    throw std::invalid_argument("HDF5: " + std::to_string(data.size()) + " values are not whole rows of " +
                                std::to_string(row_elements) + " for " + where);
  return data.size() / row_elements;
}
}  // namespace

void Dataset::append_rows(const std::vector<double>& data) const {
  append_rows(data.data(), rows_of(data, row_elements(), where("dataset")));
}

void Dataset::append_rows(const std::vector<std::int64_t>& data) const {
  append_rows(data.data(), rows_of(data, row_elements(), where("dataset")));
}

// ---- Group --------------------------------------------------------------------------------------------

bool Group::has_link(const std::string& path) const {
  // H5Lexists fails (instead of returning false) when an intermediate group is missing, so walk the
  // components one by one.
  std::string prefix;
  std::size_t pos = 0;
  if (!path.empty() && path[0] == '/') {
    prefix = "/";
    pos = 1;
  }
  while (pos < path.size()) {
    std::size_t next = path.find('/', pos);
    if (next == std::string::npos) next = path.size();
    if (next > pos) {
      if (!prefix.empty() && prefix.back() != '/') prefix += '/';
      prefix += path.substr(pos, next - pos);
      const htri_t exists = H5Lexists(id(), prefix.c_str(), H5P_DEFAULT);
      if (exists <= 0) {
        H5Eclear2(H5E_DEFAULT);
        return false;
      }
    }
    pos = next + 1;
  }
  return true;
}

std::vector<std::string> Group::link_names() const {
  H5G_info_t info;
  check(H5Gget_info(id(), &info), where("cannot get the group info"));
  std::vector<std::string> names;
  names.reserve(info.nlinks);
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t n = check(H5Lget_name_by_idx(id(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT),
                            where("cannot get the name of a link"));
    std::string name(static_cast<std::size_t>(n) + 1, '\0');
    check(H5Lget_name_by_idx(id(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT),
          where("cannot get the name of a link"));
    name.resize(static_cast<std::size_t>(n));
    names.push_back(std::move(name));
  }
  return names;
}

namespace {
// The kind of object behind a path (H5I_GROUP, H5I_DATASET, ...), or H5I_BADID if there is none.
H5I_type_t object_kind(const Group& group, const std::string& path) {
  if (!group.has_link(path)) return H5I_BADID;
  const hid_t obj = H5Oopen(group.id(), path.c_str(), H5P_DEFAULT);
  if (obj < 0) {
    H5Eclear2(H5E_DEFAULT);
    return H5I_BADID;
  }
  const H5I_type_t kind = H5Iget_type(obj);
  H5Oclose(obj);
  return kind;
}
}  // namespace

bool Group::is_group(const std::string& path) const {
  const H5I_type_t kind = object_kind(*this, path);
  return kind == H5I_GROUP || kind == H5I_FILE;
}

bool Group::is_dataset(const std::string& path) const { return object_kind(*this, path) == H5I_DATASET; }

void Group::delete_link(const std::string& path) const {
  check(H5Ldelete(id(), path.c_str(), H5P_DEFAULT), where("cannot delete link '" + path + "'"));
}

Group Group::create_group(const std::string& name) const {
  return Group(check(H5Gcreate2(id(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                     where("cannot create group '" + name + "'")),
               H5Gclose);
}

Group Group::open_group(const std::string& name) const {
  return Group(check(H5Gopen2(id(), name.c_str(), H5P_DEFAULT), where("cannot open group '" + name + "'")),
               H5Gclose);
}

Dataset Group::open_dataset(const std::string& name) const {
  return Dataset(check(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), where("cannot open dataset '" + name + "'")),
                 H5Dclose);
}

Dataset Group::write_raw(const std::string& name, const void* data, Numeric type, const Shape& shape,
                         std::size_t n_elements) const {
  const std::string what = where("dataset '" + name + "'");
  if (n_elements != element_count(shape))
    throw std::invalid_argument("HDF5: " + std::to_string(n_elements) + " values do not fill shape " +
                                describe(shape) + " of " + what);
  Handle space = make_space(shape);
  Dataset dset(check(H5Dcreate2(id(), name.c_str(), file_type(type), space.id(), H5P_DEFAULT, H5P_DEFAULT,
                                H5P_DEFAULT),
                     "cannot create " + what),
               H5Dclose);
  if (n_elements > 0)
    check(H5Dwrite(dset.id(), memory_type(type), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "cannot write " + what);
  return dset;
}

Dataset Group::write_dataset(const std::string& name, const double* data, const Shape& shape) const {
  return write_raw(name, data, Numeric::Float64, shape, element_count(shape));
}

Dataset Group::write_dataset(const std::string& name, const std::int64_t* data, const Shape& shape) const {
  return write_raw(name, data, Numeric::Int64, shape, element_count(shape));
}

Dataset Group::write_dataset(const std::string& name, const std::vector<double>& data, const Shape& shape) const {
  return write_raw(name, data.data(), Numeric::Float64, shape, data.size());
}

Dataset Group::write_dataset(const std::string& name, const std::vector<std::int64_t>& data,
                             const Shape& shape) const {
  return write_raw(name, data.data(), Numeric::Int64, shape, data.size());
}

Dataset Group::create_extendible(const std::string& name, Numeric type, const Shape& row_shape,
                                 hsize_t chunk_rows) const {
  const std::string what = where("dataset '" + name + "'");
  Shape dims{0}, maxdims{H5S_UNLIMITED}, chunk{chunk_rows > 0 ? chunk_rows : 1};
  for (hsize_t d : row_shape) {
    dims.push_back(d);
    maxdims.push_back(d);
    chunk.push_back(d > 0 ? d : 1);
  }
  Handle space = make_space(dims, &maxdims);
  Handle dcpl(check(H5Pcreate(H5P_DATASET_CREATE), "cannot create a property list for " + what), H5Pclose);
  check(H5Pset_chunk(dcpl.id(), static_cast<int>(chunk.size()), chunk.data()), "cannot set the chunks of " + what);
  return Dataset(check(H5Dcreate2(id(), name.c_str(), file_type(type), space.id(), H5P_DEFAULT, dcpl.id(),
                                  H5P_DEFAULT),
                       "cannot create " + what),
                 H5Dclose);
}

// ---- File ---------------------------------------------------------------------------------------------

File File::create(const std::string& path) {
  silence_errors();
  return File(check(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                    "cannot create file '" + path + "'"),
              H5Fclose);
}

File File::open(const std::string& path, bool writable) {
  silence_errors();
  return File(check(H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT),
                    "cannot open file '" + path + "'"),
              H5Fclose);
}

void File::flush() const { check(H5Fflush(id(), H5F_SCOPE_GLOBAL), "cannot flush file '" + file_name() + "'"); }

void write_missing_units(const Group& g, std::string (*unit_of)(const std::string& name)) {
  for (const std::string& name : g.link_names()) {
    if (g.is_group(name)) {
      write_missing_units(g.open_group(name), unit_of);
    } else if (g.is_dataset(name)) {
      const Dataset d = g.open_dataset(name);
      if (!d.has_attribute("units")) d.write_attribute("units", unit_of(name));
    }
  }
}

}  // namespace sph::h5

#include "io/h5.hpp"

#include <fmt/format.h>
#include <hdf5.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <mutex>

namespace tangle::h5 {

static_assert(sizeof(hid_t) == sizeof(std::int64_t), "hid_t is a 64-bit integer since HDF5 1.10");

namespace {

void silence_hdf5() {
  static std::once_flag once;
  std::call_once(once, [] {
    H5open();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  });
}

// The innermost (most specific) message of HDF5's error stack, then clears it.
std::string hdf5_message() {
  std::string msg;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        auto* m = static_cast<std::string*>(data);
        if (n == 0 && e->desc) *m = e->desc;
        return 0;
      },
      &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg;
}

[[noreturn]] void throw_error(const std::string& file, const std::string& object,
                              const std::string& what) {
  const std::string h = hdf5_message();
  std::string m = object.empty() ? fmt::format("{}: {}", file, what)
                                 : fmt::format("{}: {}: {}", file, object, what);
  if (!h.empty()) m += fmt::format(" (HDF5: {})", h);
  throw H5Error(m);
}

hid_t native(Elem e) {
  switch (e) {
    case Elem::F64: return H5T_NATIVE_DOUBLE;
    case Elem::U8: return H5T_NATIVE_UINT8;
    case Elem::U16: return H5T_NATIVE_UINT16;
    case Elem::U32: return H5T_NATIVE_UINT32;
    case Elem::U64: return H5T_NATIVE_UINT64;
    case Elem::I32: return H5T_NATIVE_INT32;
    case Elem::I64: return H5T_NATIVE_INT64;
  }
  return -1;
}

std::size_t elem_size(Elem e) {
  switch (e) {
    case Elem::F64: return 8;
    case Elem::U8: return 1;
    case Elem::U16: return 2;
    case Elem::U32: return 4;
    case Elem::U64: return 8;
    case Elem::I32: return 4;
    case Elem::I64: return 8;
  }
  return 0;
}

const char* elem_name(Elem e) {
  switch (e) {
    case Elem::F64: return "double";
    case Elem::U8: return "uint8";
    case Elem::U16: return "uint16";
    case Elem::U32: return "uint32";
    case Elem::U64: return "uint64";
    case Elem::I32: return "int32";
    case Elem::I64: return "int64";
  }
  return "?";
}

// Describes a stored type ("int16", "float32", "string", ...).
std::string type_name(hid_t t) {
  const H5T_class_t c = H5Tget_class(t);
  const std::size_t sz = H5Tget_size(t);
  if (c == H5T_INTEGER)
    return fmt::format("{}int{}", H5Tget_sign(t) == H5T_SGN_NONE ? "u" : "", 8 * sz);
  if (c == H5T_FLOAT) return fmt::format("float{}", 8 * sz);
  if (c == H5T_STRING) return "string";
  return "a compound or other type";
}

// May a stored type be read into memory type e without loss?
bool readable_as(hid_t stored, Elem e) {
  const H5T_class_t c = H5Tget_class(stored);
  if (e == Elem::F64) return c == H5T_FLOAT && H5Tget_size(stored) <= 8;
  if (c != H5T_INTEGER) return false;
  const std::size_t sz = H5Tget_size(stored);
  const bool stored_signed = H5Tget_sign(stored) != H5T_SGN_NONE;
  const bool mem_signed = e == Elem::I32 || e == Elem::I64;
  if (stored_signed && !mem_signed) return false;
  if (!stored_signed && mem_signed) return sz < elem_size(e);
  return sz <= elem_size(e);
}

std::string dims_text(const Dims& d) {
  std::string s = "[";
  for (std::size_t k = 0; k < d.size(); ++k) {
    if (k) s += ", ";
    s += d[k] == kAny ? std::string("*") : std::to_string(d[k]);
  }
  return s + "]";
}

Dims space_dims(hid_t space) {
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) return {};
  std::vector<hsize_t> d(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space, d.data(), nullptr);
  return Dims(d.begin(), d.end());
}

hid_t vlen_string_type() {
  const hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

// Reads a string from an attribute or a dataset of either string flavour.
template <class ReadFn>
bool read_string_value(hid_t stored, hid_t space, ReadFn&& read_fn, std::string& out) {
  if (H5Tget_class(stored) != H5T_STRING) return false;
  if (H5Sget_simple_extent_npoints(space) != 1) return false;
  if (H5Tis_variable_str(stored) > 0) {
    Id mem(vlen_string_type());
    char* p = nullptr;
    if (read_fn(mem.get(), &p) < 0) return false;
    out = p ? p : "";
#if H5_VERSION_GE(1, 12, 0)
    H5Treclaim(mem.get(), space, H5P_DEFAULT, &p);
#else
    H5Dvlen_reclaim(mem.get(), space, H5P_DEFAULT, &p);
#endif
    return true;
  }
  const std::size_t sz = H5Tget_size(stored);
  Id mem(H5Tcopy(H5T_C_S1));
  H5Tset_size(mem.get(), sz + 1);
  H5Tset_strpad(mem.get(), H5T_STR_NULLTERM);
  std::vector<char> buf(sz + 1, '\0');
  if (read_fn(mem.get(), buf.data()) < 0) return false;
  out.assign(buf.data());
  return true;
}

// The inner loop of H5_checksum_fletcher32 over t words (sum1 += w; sum2 += sum1, t
// times) in closed form: sum2 += t sum1 + sum_j (t - j) w_j, sum1 += sum_j w_j. Both are
// uint32 sums, so they wrap exactly where HDF5's do; the loop vectorizes.
template <std::size_t T>
inline void fletcher_block(const std::uint8_t* data, std::size_t t, std::uint32_t& sum1,
                           std::uint32_t& sum2) {
  if constexpr (T != 0) t = T;
  std::uint32_t b1 = 0, b2 = 0;
  for (std::size_t j = 0; j < t; ++j) {
    const std::uint32_t w = (std::uint32_t{data[2 * j]} << 8) | data[2 * j + 1];
    b1 += w;
    b2 += static_cast<std::uint32_t>(t - j) * w;
  }
  sum2 += static_cast<std::uint32_t>(t) * sum1 + b2;
  sum1 += b1;
}

constexpr std::size_t kFletcherLen = 4;  // bytes of the checksum after a chunk's data

std::uint32_t le32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

bool fletcher_matches(std::uint32_t stored, std::uint32_t computed) {
  const std::uint32_t reversed = ((computed & 0x00ff00ffu) << 8) | ((computed >> 8) & 0x00ff00ffu);
  return stored == computed || stored == reversed;
}

hsize_t row_bytes(Elem e, const std::vector<hsize_t>& d) {
  hsize_t row = elem_size(e);
  for (std::size_t k = 1; k < d.size(); ++k) row *= d[k];
  return row;
}

}  // namespace

std::uint32_t fletcher32(const void* p, std::size_t bytes) {
  const auto* data = static_cast<const std::uint8_t*>(p);
  std::size_t words = bytes / 2;
  std::uint32_t sum1 = 0, sum2 = 0;
  // 360: HDF5's block of words between two folds (the most that cannot overflow sum1).
  for (; words >= 360; words -= 360, data += 720) {
    fletcher_block<360>(data, 360, sum1, sum2);
    sum1 = (sum1 & 0xffff) + (sum1 >> 16);
    sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  }
  if (words > 0) {
    fletcher_block<0>(data, words, sum1, sum2);
    data += 2 * words;
    sum1 = (sum1 & 0xffff) + (sum1 >> 16);
    sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  }
  if (bytes % 2) {
    sum1 += std::uint32_t{*data} << 8;
    sum2 += sum1;
    sum1 = (sum1 & 0xffff) + (sum1 >> 16);
    sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  }
  sum1 = (sum1 & 0xffff) + (sum1 >> 16);
  sum2 = (sum2 & 0xffff) + (sum2 >> 16);
  return (sum2 << 16) | sum1;
}

Id& Id::operator=(Id&& o) noexcept {
  if (this != &o) {
    reset();
    id_ = o.release();
  }
  return *this;
}

void Id::reset() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE: H5Fclose(id_); break;
    case H5I_GROUP: H5Gclose(id_); break;
    case H5I_DATASET: H5Dclose(id_); break;
    case H5I_DATASPACE: H5Sclose(id_); break;
    case H5I_DATATYPE: H5Tclose(id_); break;
    case H5I_ATTR: H5Aclose(id_); break;
    case H5I_GENPROP_LST: H5Pclose(id_); break;
    default: break;
  }
  H5Eclear2(H5E_DEFAULT);
  id_ = -1;
}

std::string Group::object_path(const std::string& name) const {
  if (name.empty()) return path_;
  if (name[0] == '/') return name;
  std::string out = path_;
  if (out != "/") out += '/';
  out += name;
  return out;
}

void Group::fail(const std::string& object, const std::string& what) const {
  throw_error(ctx_->file, object_path(object), what);
}

bool Group::exists(const std::string& name) const {
  // H5Lexists needs every intermediate link to exist: walk the components.
  std::string prefix;
  std::size_t start = 0;
  while (start <= name.size()) {
    const std::size_t slash = name.find('/', start);
    const std::string comp = name.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (!comp.empty()) {
      if (!prefix.empty()) prefix += '/';
      prefix += comp;
      const htri_t r = H5Lexists(id(), prefix.c_str(), H5P_DEFAULT);
      if (r <= 0) {
        H5Eclear2(H5E_DEFAULT);
        return false;
      }
      if (slash != std::string::npos) {
        H5O_type_t type;
        H5O_info_t info;
#if H5_VERSION_GE(1, 12, 0)
        if (H5Oget_info_by_name3(id(), prefix.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
#else
        if (H5Oget_info_by_name2(id(), prefix.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
#endif
        {
          H5Eclear2(H5E_DEFAULT);
          return false;
        }
        type = info.type;
        if (type != H5O_TYPE_GROUP) return false;
      }
    }
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return true;
}

Group Group::create_group(const std::string& name) const {
  const hid_t g = H5Gcreate2(id(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  if (g < 0) fail(name, "cannot create the group");
  return Group(ctx_, std::make_shared<Id>(g), object_path(name));
}

Group Group::group(const std::string& name) const {
  if (!exists(name)) fail(name, "missing group");
  const hid_t g = H5Gopen2(id(), name.c_str(), H5P_DEFAULT);
  if (g < 0) fail(name, "cannot open the group");
  return Group(ctx_, std::make_shared<Id>(g), object_path(name));
}

std::vector<std::string> Group::members() const {
  H5G_info_t info;
  if (H5Gget_info(id(), &info) < 0) fail("", "cannot list the group");
  std::vector<std::string> out;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t len = H5Lget_name_by_idx(id(), ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (len < 0) fail("", "cannot list the group");
    std::string s(static_cast<std::size_t>(len), '\0');
    H5Lget_name_by_idx(id(), ".", H5_INDEX_NAME, H5_ITER_INC, k, s.data(), s.size() + 1, H5P_DEFAULT);
    out.push_back(std::move(s));
  }
  std::sort(out.begin(), out.end());
  return out;
}

// ---- attributes ----

bool Group::has_attr(const std::string& name) const {
  const htri_t r = H5Aexists(id(), name.c_str());
  if (r < 0) fail("", fmt::format("cannot query attribute '{}'", name));
  return r > 0;
}

namespace {
void write_attr(const Group& g, const std::string& name, hid_t file_type, hid_t mem_type,
                const Dims& dims, const void* data) {
  if (H5Aexists(g.id(), name.c_str()) > 0) H5Adelete(g.id(), name.c_str());
  std::vector<hsize_t> d(dims.begin(), dims.end());
  Id space(dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(static_cast<int>(d.size()), d.data(), nullptr));
  Id a(H5Acreate2(g.id(), name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (a.get() < 0) g.fail("", fmt::format("cannot create attribute '{}'", name));
  if (H5Awrite(a.get(), mem_type, data) < 0) g.fail("", fmt::format("cannot write attribute '{}'", name));
}

// Opens attribute `name`, checks that it holds `count` values readable as `e`
// (count = 0: any number) and reads them.
template <class T>
std::vector<T> read_attr(const Group& g, const std::string& name, Elem e, std::size_t count) {
  if (!g.has_attr(name)) g.fail("", fmt::format("missing attribute '{}'", name));
  Id a(H5Aopen(g.id(), name.c_str(), H5P_DEFAULT));
  if (a.get() < 0) g.fail("", fmt::format("cannot open attribute '{}'", name));
  Id type(H5Aget_type(a.get()));
  Id space(H5Aget_space(a.get()));
  if (!readable_as(type.get(), e))
    g.fail("", fmt::format("attribute '{}' is {}, expected {}", name, type_name(type.get()), elem_name(e)));
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0 || (count > 0 && static_cast<std::size_t>(n) != count))
    g.fail("", fmt::format("attribute '{}' has {} values, expected {}", name, n, count));
  std::vector<T> out(static_cast<std::size_t>(n));
  if (n > 0 && H5Aread(a.get(), native(e), out.data()) < 0)
    g.fail("", fmt::format("cannot read attribute '{}'", name));
  return out;
}
}  // namespace

void Group::set_attr(const std::string& name, double v) const {
  write_attr(*this, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {}, &v);
}
void Group::set_attr(const std::string& name, std::uint64_t v) const {
  write_attr(*this, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, {}, &v);
}
void Group::set_attr(const std::string& name, std::int64_t v) const {
  write_attr(*this, name, H5T_STD_I64LE, H5T_NATIVE_INT64, {}, &v);
}
void Group::set_attr(const std::string& name, const std::string& v) const {
  Id t(vlen_string_type());
  const char* p = v.c_str();
  write_attr(*this, name, t.get(), t.get(), {}, &p);
}
void Group::set_attr(const std::string& name, std::span<const double> v) const {
  write_attr(*this, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, Dims{v.size()}, v.data());
}

double Group::attr_double(const std::string& name) const {
  return read_attr<double>(*this, name, Elem::F64, 1)[0];
}
std::uint64_t Group::attr_u64(const std::string& name) const {
  return read_attr<std::uint64_t>(*this, name, Elem::U64, 1)[0];
}
std::int64_t Group::attr_i64(const std::string& name) const {
  return read_attr<std::int64_t>(*this, name, Elem::I64, 1)[0];
}
std::vector<double> Group::attr_doubles(const std::string& name) const {
  return read_attr<double>(*this, name, Elem::F64, 0);
}
std::string Group::attr_string(const std::string& name) const {
  if (!has_attr(name)) fail("", fmt::format("missing attribute '{}'", name));
  Id a(H5Aopen(id(), name.c_str(), H5P_DEFAULT));
  if (a.get() < 0) fail("", fmt::format("cannot open attribute '{}'", name));
  Id type(H5Aget_type(a.get()));
  Id space(H5Aget_space(a.get()));
  std::string out;
  if (!read_string_value(type.get(), space.get(),
                         [&](hid_t mem, void* buf) { return H5Aread(a.get(), mem, buf); }, out))
    fail("", fmt::format("attribute '{}' is {}, expected a string", name, type_name(type.get())));
  return out;
}

// ---- datasets ----

namespace {

// How write lays out a checksummed dataset: chunks of chunk_rows whole rows along the
// first dimension, each stored as its chunk_bytes() of data (the last one padded with
// zeros, HDF5's fill value) and their Fletcher32, as H5Z_filter_fletcher32 stores them.
struct ChunkLayout {
  std::size_t rows = 0;        // extent of the first dimension
  std::size_t row = 0;         // bytes of a row
  std::size_t chunk_rows = 0;
  std::size_t chunk_bytes() const { return chunk_rows * row; }
  std::size_t chunks() const { return (rows + chunk_rows - 1) / chunk_rows; }
  std::size_t rows_of(std::size_t k) const { return std::min(chunk_rows, rows - k * chunk_rows); }
};

// Equal chunks of whole rows, none above `target` bytes (but at least one row): the
// padding of the last one stays below one row per chunk.
ChunkLayout plan_chunks(std::size_t rows, std::size_t row, std::size_t target) {
  const std::size_t most = std::max<std::size_t>(target / row, 1);  // rows of a chunk at most
  const std::size_t chunks = (rows + most - 1) / most;
  return {rows, row, (rows + chunks - 1) / chunks};
}

// The layout of dataset ds when it is one that read_chunks can read: chunked in whole
// rows, Fletcher32 its only filter, stored in the memory type e.
bool checksummed_layout(hid_t ds, hid_t stored, Elem e, const std::vector<hsize_t>& d, ChunkLayout& out) {
  if (H5Tequal(stored, native(e)) <= 0) return false;
  Id dcpl(H5Dget_create_plist(ds));
  if (dcpl.get() < 0 || H5Pget_layout(dcpl.get()) != H5D_CHUNKED || H5Pget_nfilters(dcpl.get()) != 1)
    return false;
  unsigned flags = 0, config = 0;
  std::size_t nvalues = 0;
  if (H5Pget_filter2(dcpl.get(), 0, &flags, &nvalues, nullptr, 0, nullptr, &config) != H5Z_FILTER_FLETCHER32)
    return false;
  std::vector<hsize_t> chunk(d.size());
  if (d.empty() || H5Pget_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) != static_cast<int>(d.size()))
    return false;
  for (std::size_t k = 1; k < d.size(); ++k)
    if (chunk[k] != d[k]) return false;
  out = {static_cast<std::size_t>(d[0]), static_cast<std::size_t>(row_bytes(e, d)),
         static_cast<std::size_t>(chunk[0])};
  return out.chunk_rows > 0;
}

// Chunks handled per batch: filled or checked by the threads, then written or read by
// this one.
std::size_t chunk_batch() { return static_cast<std::size_t>(std::max(4, 2 * omp_get_max_threads())); }

using RowsCall = void (*)(void*, std::uint64_t, std::uint64_t, void*);

void write_chunks(const Group& g, const std::string& name, hid_t ds, const ChunkLayout& L,
                  std::vector<std::uint8_t>& scratch, void* self, RowsCall fill) {
  const std::size_t cb = L.chunk_bytes(), stride = cb + kFletcherLen;
  const std::size_t chunks = L.chunks(), batch = chunk_batch();
  scratch.resize(std::max(scratch.size(), std::min(batch, chunks) * stride));
  std::vector<hsize_t> offset(H5Sget_simple_extent_ndims(Id(H5Dget_space(ds)).get()), 0);
  for (std::size_t first = 0; first < chunks; first += batch) {
    const std::size_t nb = std::min(batch, chunks - first);
#pragma omp parallel for schedule(dynamic, 1) if (nb > 1)
    for (std::size_t j = 0; j < nb; ++j) {
      const std::size_t k = first + j, rows = L.rows_of(k);
      std::uint8_t* b = scratch.data() + j * stride;
      fill(self, k * L.chunk_rows, rows, b);
      if (rows < L.chunk_rows) std::memset(b + rows * L.row, 0, cb - rows * L.row);
      const std::uint32_t sum = fletcher32(b, cb);
      for (std::size_t i = 0; i < kFletcherLen; ++i) b[cb + i] = static_cast<std::uint8_t>(sum >> (8 * i));
    }
    for (std::size_t j = 0; j < nb; ++j) {
      offset[0] = (first + j) * L.chunk_rows;
      if (H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset.data(), stride, scratch.data() + j * stride) < 0)
        g.fail(name, fmt::format("cannot write chunk {} of the dataset", first + j));
    }
  }
}

void read_chunks(const Group& g, const std::string& name, hid_t ds, const ChunkLayout& L,
                 std::vector<std::uint8_t>& scratch, void* self, RowsCall take) {
  const std::size_t cb = L.chunk_bytes(), stride = cb + kFletcherLen;
  const std::size_t chunks = L.chunks(), batch = chunk_batch();
  scratch.resize(std::max(scratch.size(), std::min(batch, chunks) * stride));
  std::vector<hsize_t> offset(H5Sget_simple_extent_ndims(Id(H5Dget_space(ds)).get()), 0);
  for (std::size_t first = 0; first < chunks; first += batch) {
    const std::size_t nb = std::min(batch, chunks - first);
    for (std::size_t j = 0; j < nb; ++j) {
      const std::size_t k = first + j;
      offset[0] = k * L.chunk_rows;
      hsize_t size = 0;
      if (H5Dget_chunk_storage_size(ds, offset.data(), &size) < 0)
        g.fail(name, fmt::format("cannot find chunk {} of the dataset (corrupted?)", k));
      if (size != stride)
        g.fail(name, fmt::format("chunk {} has {} bytes stored, expected {} (corrupted?)", k, size, stride));
      std::uint32_t mask = 0;
      if (H5Dread_chunk(ds, H5P_DEFAULT, offset.data(), &mask, scratch.data() + j * stride) < 0)
        g.fail(name, fmt::format("cannot read chunk {} of the dataset (corrupted?)", k));
      if (mask != 0) g.fail(name, fmt::format("chunk {} was stored without its Fletcher32 checksum", k));
    }
    std::size_t bad = chunks;
#pragma omp parallel for schedule(dynamic, 1) reduction(min : bad) if (nb > 1)
    for (std::size_t j = 0; j < nb; ++j) {
      const std::size_t k = first + j;
      const std::uint8_t* b = scratch.data() + j * stride;
      if (fletcher_matches(le32(b + cb), fletcher32(b, cb)))
        take(self, k * L.chunk_rows, L.rows_of(k), const_cast<std::uint8_t*>(b));
      else
        bad = std::min(bad, k);
    }
    if (bad < chunks)
      g.fail(name, fmt::format("cannot read the dataset (corrupted?): data error detected by "
                               "Fletcher32 checksum in chunk {} of {}", bad, chunks));
  }
}

}  // namespace

Id Group::create_dataset(const std::string& name, Elem e, const std::vector<hsize_t>& d,
                         std::size_t* chunk_rows) const {
  std::uint64_t total = 1;
  for (hsize_t x : d) total *= x;
  Id space(H5Screate_simple(static_cast<int>(d.size()), d.data(), nullptr));
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE));
  *chunk_rows = 0;
  if (ctx_->options.checksum && total > 0) {
    const ChunkLayout L = plan_chunks(d[0], row_bytes(e, d), ctx_->options.chunk_bytes);
    std::vector<hsize_t> chunk = d;
    chunk[0] = L.chunk_rows;
    if (H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) < 0 ||
        H5Pset_fletcher32(dcpl.get()) < 0)
      fail(name, "cannot set up the checksummed layout");
    *chunk_rows = L.chunk_rows;
  }
  if (H5Lexists(id(), name.c_str(), H5P_DEFAULT) > 0) fail(name, "dataset exists already");
  H5Eclear2(H5E_DEFAULT);
  Id ds(H5Dcreate2(id(), name.c_str(), native(e), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  if (ds.get() < 0) fail(name, "cannot create the dataset");
  return ds;
}

void Group::write_raw(const std::string& name, Elem e, const void* data, std::size_t count,
                      const Dims& dims) const {
  std::uint64_t total = 1;
  for (std::uint64_t d : dims) total *= d;
  if (dims.empty() || total != count)
    fail(name, fmt::format("{} values do not fill the shape {}", count, dims_text(dims)));
  const std::vector<hsize_t> d(dims.begin(), dims.end());
  std::size_t chunk_rows = 0;
  Id ds = create_dataset(name, e, d, &chunk_rows);
  if (total == 0) return;
  if (chunk_rows == 0) {
    if (H5Dwrite(ds.get(), native(e), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
      fail(name, "cannot write the dataset");
    return;
  }
  const ChunkLayout L{static_cast<std::size_t>(d[0]), static_cast<std::size_t>(row_bytes(e, d)), chunk_rows};
  struct Src {
    const std::uint8_t* p;
    std::size_t row;
  } src{static_cast<const std::uint8_t*>(data), L.row};
  write_chunks(*this, name, ds.get(), L, ctx_->scratch, &src, [](void* s, std::uint64_t first, std::uint64_t rows, void* out) {
    const Src& c = *static_cast<const Src*>(s);
    std::memcpy(out, c.p + first * c.row, rows * c.row);
  });
}

void Group::write_rows_impl(const std::string& name, Elem e, const Dims& dims, RowsFn fill) const {
  if (dims.empty()) fail(name, "a dataset written by rows needs a shape");
  const std::vector<hsize_t> d(dims.begin(), dims.end());
  std::size_t chunk_rows = 0;
  Id ds = create_dataset(name, e, d, &chunk_rows);
  std::uint64_t total = 1;
  for (hsize_t x : d) total *= x;
  if (total == 0) return;
  if (chunk_rows == 0) {
    std::vector<std::uint8_t> all(static_cast<std::size_t>(total * elem_size(e)));
    fill.call(fill.self, 0, d[0], all.data());
    if (H5Dwrite(ds.get(), native(e), H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data()) < 0)
      fail(name, "cannot write the dataset");
    return;
  }
  const ChunkLayout L{static_cast<std::size_t>(d[0]), static_cast<std::size_t>(row_bytes(e, d)), chunk_rows};
  write_chunks(*this, name, ds.get(), L, ctx_->scratch, fill.self, fill.call);
}

Id Group::open_dataset(const std::string& name, Elem e, const Dims* expected, Dims& d, Id& type) const {
  if (!exists(name)) fail(name, "missing dataset");
  Id ds(H5Dopen2(id(), name.c_str(), H5P_DEFAULT));
  if (ds.get() < 0) fail(name, "cannot open the dataset");
  type = Id(H5Dget_type(ds.get()));
  Id space(H5Dget_space(ds.get()));
  if (!readable_as(type.get(), e))
    fail(name, fmt::format("dataset is {}, expected {}", type_name(type.get()), elem_name(e)));
  d = space_dims(space.get());
  if (expected) {
    bool ok = expected->size() == d.size();
    for (std::size_t k = 0; ok && k < d.size(); ++k) ok = (*expected)[k] == kAny || (*expected)[k] == d[k];
    if (!ok) fail(name, fmt::format("shape {}, expected {}", dims_text(d), dims_text(*expected)));
  }
  return ds;
}

void Group::read_raw_impl(const std::string& name, Elem e, const Dims* expected, Dims* dims_out,
                          AllocFn alloc) const {
  Dims d;
  Id type;
  Id ds = open_dataset(name, e, expected, d, type);
  std::uint64_t total = 1;
  for (std::uint64_t x : d) total *= x;
  void* buf = alloc.call(alloc.self, static_cast<std::size_t>(total));
  if (total > 0) {
    const std::vector<hsize_t> hd(d.begin(), d.end());
    ChunkLayout L;
    if (checksummed_layout(ds.get(), type.get(), e, hd, L)) {
      struct Dst {
        std::uint8_t* p;
        std::size_t row;
      } dst{static_cast<std::uint8_t*>(buf), L.row};
      read_chunks(*this, name, ds.get(), L, ctx_->scratch, &dst, [](void* s, std::uint64_t first, std::uint64_t rows, void* in) {
        const Dst& c = *static_cast<const Dst*>(s);
        std::memcpy(c.p + first * c.row, in, rows * c.row);
      });
    } else {
      H5Eclear2(H5E_DEFAULT);
      if (H5Dread(ds.get(), native(e), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) < 0)
        fail(name, "cannot read the dataset (corrupted?)");
    }
  }
  if (dims_out) *dims_out = d;
}

void Group::read_rows_impl(const std::string& name, Elem e, const Dims& expected, RowsFn take) const {
  for (std::uint64_t x : expected)
    if (x == kAny) fail(name, "read_rows needs the whole shape");
  Dims d;
  Id type;
  Id ds = open_dataset(name, e, &expected, d, type);
  std::uint64_t total = 1;
  for (std::uint64_t x : d) total *= x;
  if (total == 0) return;
  const std::vector<hsize_t> hd(d.begin(), d.end());
  ChunkLayout L;
  if (checksummed_layout(ds.get(), type.get(), e, hd, L)) {
    read_chunks(*this, name, ds.get(), L, ctx_->scratch, take.self, take.call);
    return;
  }
  H5Eclear2(H5E_DEFAULT);
  std::vector<std::uint8_t> all(static_cast<std::size_t>(total * elem_size(e)));
  if (H5Dread(ds.get(), native(e), H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data()) < 0)
    fail(name, "cannot read the dataset (corrupted?)");
  take.call(take.self, 0, d[0], all.data());
}

Dims Group::shape(const std::string& name) const {
  if (!exists(name)) fail(name, "missing dataset");
  Id ds(H5Dopen2(id(), name.c_str(), H5P_DEFAULT));
  if (ds.get() < 0) fail(name, "cannot open the dataset");
  Id space(H5Dget_space(ds.get()));
  return space_dims(space.get());
}

void Group::write_string(const std::string& name, const std::string& text) const {
  Id t(vlen_string_type());
  Id space(H5Screate(H5S_SCALAR));
  Id ds(H5Dcreate2(id(), name.c_str(), t.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (ds.get() < 0) fail(name, "cannot create the string dataset");
  const char* p = text.c_str();
  if (H5Dwrite(ds.get(), t.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &p) < 0)
    fail(name, "cannot write the string dataset");
}

std::string Group::read_string(const std::string& name) const {
  if (!exists(name)) fail(name, "missing dataset");
  Id ds(H5Dopen2(id(), name.c_str(), H5P_DEFAULT));
  if (ds.get() < 0) fail(name, "cannot open the dataset");
  Id type(H5Dget_type(ds.get()));
  Id space(H5Dget_space(ds.get()));
  std::string out;
  if (!read_string_value(type.get(), space.get(),
                         [&](hid_t mem, void* buf) {
                           return H5Dread(ds.get(), mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
                         },
                         out))
    fail(name, fmt::format("dataset is {}, expected one string (or it cannot be read)",
                           type_name(type.get())));
  return out;
}

// ---- files ----

bool is_hdf5(const std::filesystem::path& path) {
  silence_hdf5();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  const htri_t r = H5Fis_hdf5(path.c_str());
  H5Eclear2(H5E_DEFAULT);
  return r > 0;
}

File File::create(const std::filesystem::path& path, FileOptions options) {
  silence_hdf5();
  Id fapl(H5Pcreate(H5P_FILE_ACCESS));
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_LATEST);
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get());
  if (f < 0) throw_error(path.string(), "", "cannot create the file");
  return File(std::make_shared<const Ctx>(Ctx{path.string(), options, {}}), std::make_shared<Id>(f));
}

File File::open(const std::filesystem::path& path, bool writable) {
  silence_hdf5();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw H5Error(fmt::format("{}: no such file", path.string()));
  if (!std::filesystem::is_regular_file(path, ec))
    throw H5Error(fmt::format("{}: not a regular file", path.string()));
  const htri_t h = H5Fis_hdf5(path.c_str());
  if (h == 0) {
    H5Eclear2(H5E_DEFAULT);
    throw H5Error(fmt::format("{}: not an HDF5 file (no HDF5 signature)", path.string()));
  }
  const hid_t f = H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw_error(path.string(), "", "cannot open the file (truncated or damaged?)");
  return File(std::make_shared<const Ctx>(Ctx{path.string(), {}, {}}), std::make_shared<Id>(f));
}

void File::flush() const {
  if (H5Fflush(id(), H5F_SCOPE_GLOBAL) < 0) throw_error(file_name(), "", "cannot flush the file");
}

void File::close() {
  if (!is_open()) return;
  const hid_t f = id_->release();
  if (H5Fclose(f) < 0) throw_error(file_name(), "", "cannot close the file");
}

}  // namespace tangle::h5

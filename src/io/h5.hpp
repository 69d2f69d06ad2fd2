// A thin RAII wrapper over the HDF5 C API: files, groups, attributes and datasets,
// with every error turned into an H5Error that names the file and the object.
// HDF5's own error printing is silenced; its innermost message is appended to ours.
//
//   #include "io/h5.hpp"
//   using namespace tangle;
//   h5::File f = h5::File::open("runs/x/snapshots/snap_000003.h5");   // read-only
//   std::string fmt = f.attr_string("format");                        // "tangle-snapshot"
//   const std::uint64_t n = f.attr_u64("N");
//   h5::Group p = f.group("particles");
//   std::vector<double> x = p.read<double>("x", {n, 3});              // row-major N x 3
//   std::vector<std::uint32_t> id = p.read<std::uint32_t>("id", {n});
//   h5::Dims d;  auto fn = f.read<double>("contacts/fn", &d);         // any shape, d = {M}
//   bool has = f.exists("contacts");
//   for (const std::string& k : f.group("types").members()) ...       // sorted by name
//
//   h5::File out = h5::File::create("a.h5", {.checksum = true});     // truncates
//   out.set_attr("version", std::int64_t{1});
//   h5::Group g = out.create_group("particles");
//   g.write<double>("x", std::span<const double>(xs), {n, 3});
//   g.write<std::uint32_t>("id", ids);                                // 1-D from a vector
//   out.write_string("case_text", text);                              // scalar string dataset
//   out.flush(); out.close();                                         // close() throws on failure
//
// Element types of datasets: double, uint8, uint16, uint32, uint64, int32, int64.
// Attributes: double, uint64, int64, string (variable length UTF-8), double arrays.
// Reading converts between the widths of one class (a uint16 dataset read as uint32,
// a float as double), but refuses a float read as an integer, an integer read into a
// narrower or unsigned-from-signed type, a string read as a number: a type mismatch
// is an H5Error, not a silent conversion. `read(name, expected)` checks the shape;
// kAny in `expected` matches any extent of that dimension.
//
// With FileOptions::checksum, every non-empty dataset written through the file is
// chunked and carries HDF5's Fletcher32 checksum, so a corrupted byte of its data
// makes the read fail (metadata has its own checksums in the 1.8 file format, which
// every file uses). Such datasets are written and read chunk by chunk past HDF5's
// filter pipeline (H5Dwrite_chunk, H5Dread_chunk) with the checksums computed here by
// OpenMP threads: the file is the one HDF5's filter would write, and HDF5 (h5py,
// h5dump) reads and verifies it as usual. Reading a dataset that needs a type
// conversion, or that has other filters, goes through H5Dread. Not thread-safe
// (neither is the serial HDF5 library): use one thread for I/O; the OpenMP threads of
// the checksums never call HDF5.
#pragma once
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace tangle {

// Any HDF5 failure: the message names the file and the object, then what HDF5 said.
struct H5Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

namespace h5 {

using Dims = std::vector<std::uint64_t>;
inline constexpr std::uint64_t kAny = std::numeric_limits<std::uint64_t>::max();

enum class Elem : std::uint8_t { F64, U8, U16, U32, U64, I32, I64 };
template <class T> constexpr Elem elem_of() = delete;
template <> constexpr Elem elem_of<double>() { return Elem::F64; }
template <> constexpr Elem elem_of<std::uint8_t>() { return Elem::U8; }
template <> constexpr Elem elem_of<std::uint16_t>() { return Elem::U16; }
template <> constexpr Elem elem_of<std::uint32_t>() { return Elem::U32; }
template <> constexpr Elem elem_of<std::uint64_t>() { return Elem::U64; }
template <> constexpr Elem elem_of<std::int32_t>() { return Elem::I32; }
template <> constexpr Elem elem_of<std::int64_t>() { return Elem::I64; }

// An owned HDF5 identifier (hid_t, a 64-bit integer): closed with the function that
// matches its kind.
class Id {
 public:
  Id() = default;
  explicit Id(std::int64_t id) : id_(id) {}
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  Id(Id&& o) noexcept : id_(o.release()) {}
  Id& operator=(Id&& o) noexcept;
  ~Id() { reset(); }
  std::int64_t get() const { return id_; }
  std::int64_t release() {
    const std::int64_t r = id_;
    id_ = -1;
    return r;
  }
  void reset();  // closes, ignoring errors

 private:
  std::int64_t id_ = -1;
};

struct FileOptions {
  bool checksum = false;  // chunk every non-empty dataset with the Fletcher32 filter
  // With checksum: the largest chunk [bytes]. A dataset is cut along its first
  // dimension into ceil(bytes / chunk_bytes) chunks of whole rows, as equal as whole
  // rows allow (HDF5 stores the last one padded to the full chunk). 1 MiB: a chunk is
  // filled and checksummed in one core's L2 (1 MiB here); 4 MiB chunks wrote 10^6
  // crosses' checkpoint ~0.5 s slower (bench/RESULTS.md, "Checkpoint at 10^6").
  std::size_t chunk_bytes = std::size_t{1} << 20;
};

// HDF5's Fletcher32 checksum (H5_checksum_fletcher32: big-endian 16-bit words, both
// sums folded every 360 words, uint32 wrap-around and all), bit for bit: HDF5's filter
// verifies what write() stored and read() verifies what HDF5's filter stored.
std::uint32_t fletcher32(const void* data, std::size_t bytes);

// A file or a group: attributes on it, datasets and groups below it. Copies share
// the underlying handle.
class Group {
 public:
  const std::string& file_name() const { return ctx_->file; }
  const std::string& path() const { return path_; }  // "/" or "/particles"

  Group create_group(const std::string& name) const;  // fails if it exists
  Group group(const std::string& name) const;         // fails if missing
  bool exists(const std::string& name) const;         // a link of that relative path
  std::vector<std::string> members() const;           // names of the links, sorted

  bool has_attr(const std::string& name) const;
  void set_attr(const std::string& name, double v) const;
  void set_attr(const std::string& name, std::uint64_t v) const;
  void set_attr(const std::string& name, std::int64_t v) const;
  void set_attr(const std::string& name, int v) const { set_attr(name, std::int64_t{v}); }
  void set_attr(const std::string& name, const std::string& v) const;
  void set_attr(const std::string& name, const char* v) const { set_attr(name, std::string(v)); }
  void set_attr(const std::string& name, std::span<const double> v) const;
  double attr_double(const std::string& name) const;
  std::uint64_t attr_u64(const std::string& name) const;
  std::int64_t attr_i64(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  std::vector<double> attr_doubles(const std::string& name) const;

  // Writes a dataset of the given shape (row-major, data.size() = product of dims).
  template <class T>
  void write(const std::string& name, std::span<const T> data, const Dims& dims) const {
    write_raw(name, elem_of<T>(), data.data(), data.size(), dims);
  }
  template <class T>
  void write(const std::string& name, const std::vector<T>& data) const {
    write_raw(name, elem_of<T>(), data.data(), data.size(), Dims{data.size()});
  }
  // Reads a whole dataset; its shape goes to *dims when given.
  template <class T>
  std::vector<T> read(const std::string& name, Dims* dims = nullptr) const {
    std::vector<T> out;
    read_raw(name, elem_of<T>(), nullptr, dims, [&](std::size_t n) {
      out.resize(n);
      return static_cast<void*>(out.data());
    });
    return out;
  }
  // Reads a whole dataset whose shape must be `expected` (kAny: any extent).
  template <class T>
  std::vector<T> read(const std::string& name, const Dims& expected) const {
    std::vector<T> out;
    read_raw(name, elem_of<T>(), &expected, nullptr, [&](std::size_t n) {
      out.resize(n);
      return static_cast<void*>(out.data());
    });
    return out;
  }
  // Row-wise I/O, for data that is not one contiguous array of the stored layout
  // (columns of an array of structs, reordered components): no full-size staging copy.
  // A row is the product of dims[1:] values.
  //
  // write_rows: fill(first, rows, out) writes rows [first, first + rows) into out (room
  // for rows x row values of T).
  // read_rows: the dataset's shape must be `expected` (no kAny); take(first, rows, in)
  // receives rows [first, first + rows) of it, checksum verified. On a failure some
  // rows may have been taken already.
  // With FileOptions::checksum (and for reading a dataset that write wrote with it),
  // fill and take are called chunk by chunk from OpenMP threads, for disjoint ranges:
  // they must not throw nor call HDF5.
  template <class T, class Fill>
  void write_rows(const std::string& name, const Dims& dims, Fill&& fill) const {
    write_rows_impl(name, elem_of<T>(), dims, RowsFn{&fill, [](void* f, std::uint64_t first, std::uint64_t rows, void* buf) {
                      (*static_cast<Fill*>(f))(first, rows, static_cast<T*>(buf));
                    }});
  }
  template <class T, class Take>
  void read_rows(const std::string& name, const Dims& expected, Take&& take) const {
    read_rows_impl(name, elem_of<T>(), expected, RowsFn{&take, [](void* f, std::uint64_t first, std::uint64_t rows, void* buf) {
                     (*static_cast<Take*>(f))(first, rows, static_cast<const T*>(buf));
                   }});
  }
  Dims shape(const std::string& name) const;

  // A scalar variable-length string dataset (for texts too long for an attribute).
  void write_string(const std::string& name, const std::string& text) const;
  std::string read_string(const std::string& name) const;

  std::int64_t id() const { return id_->get(); }

  // "file: object: what (HDF5: ...)" for an error about `object` below this group.
  [[noreturn]] void fail(const std::string& object, const std::string& what) const;
  std::string object_path(const std::string& name) const;

 protected:
  struct Ctx {
    std::string file;
    FileOptions options;
    // The chunks of the dataset being written or read, with their checksums (reused
    // from dataset to dataset: fresh memory is expensive to touch).
    mutable std::vector<std::uint8_t> scratch;
  };
  Group(std::shared_ptr<const Ctx> ctx, std::shared_ptr<Id> id, std::string path)
      : ctx_(std::move(ctx)), id_(std::move(id)), path_(std::move(path)) {}
  Group() = default;

  template <class Alloc>
  void read_raw(const std::string& name, Elem e, const Dims* expected, Dims* dims_out,
                Alloc&& alloc) const {
    read_raw_impl(name, e, expected, dims_out, AllocFn{&alloc, [](void* a, std::size_t n) {
                                                         return (*static_cast<Alloc*>(a))(n);
                                                       }});
  }
  struct AllocFn {
    void* self;
    void* (*call)(void*, std::size_t);
  };
  struct RowsFn {
    void* self;
    void (*call)(void*, std::uint64_t first, std::uint64_t rows, void* buf);
  };
  void write_rows_impl(const std::string& name, Elem e, const Dims& dims, RowsFn fill) const;
  // Creates dataset name (chunked and checksummed with the file's option; *chunk_rows
  // is then the rows of a chunk, else 0). The handle is an hid_t.
  Id create_dataset(const std::string& name, Elem e, const std::vector<unsigned long long>& dims,
                    std::size_t* chunk_rows) const;
  // Opens dataset name, checks that it reads as e with shape `expected` (when given).
  Id open_dataset(const std::string& name, Elem e, const Dims* expected, Dims& dims, Id& type) const;
  void read_rows_impl(const std::string& name, Elem e, const Dims& expected, RowsFn take) const;
  void write_raw(const std::string& name, Elem e, const void* data, std::size_t count,
                 const Dims& dims) const;
  void read_raw_impl(const std::string& name, Elem e, const Dims* expected, Dims* dims_out,
                     AllocFn alloc) const;

  std::shared_ptr<const Ctx> ctx_;
  std::shared_ptr<Id> id_;
  std::string path_;
};

class File : public Group {
 public:
  File() = default;
  // Creates (truncating) a file in the HDF5 1.8 format (metadata checksums).
  static File create(const std::filesystem::path& path, FileOptions options = {});
  // Opens an existing file; a missing file, or one that is not HDF5, is an H5Error.
  static File open(const std::filesystem::path& path, bool writable = false);
  void flush() const;
  // Closes the file now, reporting a failure (File's destructor ignores them). Groups
  // opened from this file must have been destroyed first.
  void close();
  bool is_open() const { return id_ && id_->get() >= 0; }

 private:
  File(std::shared_ptr<const Ctx> ctx, std::shared_ptr<Id> id)
      : Group(std::move(ctx), std::move(id), std::string(1, '/')) {}
};

// True when the file exists and has the HDF5 signature.
bool is_hdf5(const std::filesystem::path& path);

}  // namespace h5
}  // namespace tangle

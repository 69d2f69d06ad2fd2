// The checksummed datasets of io/h5.hpp: written and read chunk by chunk past HDF5's
// filter pipeline, they must be exactly what HDF5's Fletcher32 filter writes and
// verifies, both ways, and a damaged chunk must be refused.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "io/h5.hpp"

namespace tangle {
namespace {

namespace fs = std::filesystem;

// One file per name (each test uses its own names: ctest runs the tests in parallel),
// overwritten by the next run.
fs::path temp_file(const std::string& name) { return fs::temp_directory_path() / ("tangle_h5_test_" + name); }

// The checksum HDF5's own filter stores for one chunk holding `bytes` (the 4 bytes
// after the chunk's data, little-endian).
std::uint32_t hdf5_fletcher32(const std::vector<std::uint8_t>& bytes) {
  const fs::path p = temp_file("filter.h5");
  const hid_t f = H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t n = bytes.size();
  const hid_t space = H5Screate_simple(1, &n, nullptr);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 1, &n);
  H5Pset_fletcher32(dcpl);
  const hid_t ds = H5Dcreate2(f, "d", H5T_NATIVE_UINT8, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  H5Dwrite(ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data());
  H5Dflush(ds);
  const hsize_t offset = 0;
  hsize_t size = 0;
  H5Dget_chunk_storage_size(ds, &offset, &size);
  std::vector<std::uint8_t> raw(size);
  std::uint32_t mask = 0;
  H5Dread_chunk(ds, H5P_DEFAULT, &offset, &mask, raw.data());
  H5Dclose(ds);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_EQ(size, bytes.size() + 4);
  EXPECT_EQ(mask, 0u);
  std::uint32_t s = 0;
  for (int b = 0; b < 4; ++b) s |= std::uint32_t{raw[bytes.size() + b]} << (8 * b);
  return s;
}

TEST(H5, Fletcher32IsHdf5sBitForBit) {
  std::mt19937_64 rng(3);
  // Lengths around HDF5's 360-word fold, odd ones, and patterns where its uint32 sums
  // wrap (long runs of 0xff) or stay zero.
  for (std::size_t len : {1u, 2u, 3u, 719u, 720u, 721u, 1440u, 1441u, 65536u, 100001u, 1u << 20}) {
    for (int pattern = 0; pattern < 4; ++pattern) {
      std::vector<std::uint8_t> b(len);
      for (std::size_t k = 0; k < len; ++k) {
        if (pattern == 0) b[k] = 0;
        if (pattern == 1) b[k] = 0xff;
        if (pattern == 2) b[k] = static_cast<std::uint8_t>(rng());
        if (pattern == 3) b[k] = k % 7 == 0 ? 0x00 : 0xfe;
      }
      EXPECT_EQ(h5::fletcher32(b.data(), b.size()), hdf5_fletcher32(b)) << "length " << len << ", pattern " << pattern;
    }
  }
}

std::vector<double> values(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = u(rng);
  return v;
}

// HDF5's own reader (the filter pipeline verifies the checksums): a whole dataset.
template <class T>
std::vector<T> hdf5_read(const fs::path& p, const char* name, hid_t type, herr_t* status) {
  const hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
  const hid_t space = H5Dget_space(ds);
  std::vector<T> out(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)));
  *status = H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Sclose(space);
  H5Dclose(ds);
  H5Fclose(f);
  return out;
}

std::uint64_t chunks_of(const fs::path& p, const char* name) {
  const hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
  const hid_t space = H5Dget_space(ds);
  hsize_t n = 0;
  H5Dget_num_chunks(ds, space, &n);
  H5Sclose(space);
  H5Dclose(ds);
  H5Fclose(f);
  return n;
}

TEST(H5, ChecksummedDatasetsAreWhatHdf5WritesAndReads) {
  const fs::path p = temp_file("many_chunks.h5");
  const std::vector<double> x = values(3 * 1237, 1);
  std::vector<std::uint16_t> t(777);
  for (std::size_t k = 0; k < t.size(); ++k) t[k] = static_cast<std::uint16_t>(65535 - 7 * k);
  {
    // Chunks of at most 1000 bytes: 1237 rows of 24 bytes in 31 chunks of 40 rows,
    // the last one padded.
    h5::File f = h5::File::create(p, {.checksum = true, .chunk_bytes = 1000});
    const h5::Group g = f.create_group("g");
    g.write<double>("x", std::span<const double>(x), {1237, 3});
    g.write<std::uint16_t>("t", t);
    g.write_rows<double>("neg", {1237, 3}, [&](std::uint64_t first, std::uint64_t rows, double* out) {
      for (std::uint64_t k = 0; k < 3 * rows; ++k) out[k] = -x[3 * first + k];
    });
    f.close();
  }
  EXPECT_EQ(chunks_of(p, "g/x"), 31u);
  EXPECT_EQ(chunks_of(p, "g/t"), 2u);
  herr_t status = -1;
  EXPECT_EQ(hdf5_read<double>(p, "g/x", H5T_NATIVE_DOUBLE, &status), x);
  EXPECT_GE(status, 0);
  EXPECT_EQ(hdf5_read<std::uint16_t>(p, "g/t", H5T_NATIVE_UINT16, &status), t);
  EXPECT_GE(status, 0);
  const std::vector<double> neg = hdf5_read<double>(p, "g/neg", H5T_NATIVE_DOUBLE, &status);
  EXPECT_GE(status, 0);
  for (std::size_t k = 0; k < x.size(); ++k) ASSERT_EQ(neg[k], -x[k]);

  const h5::File f = h5::File::open(p);
  const h5::Group g = f.group("g");
  EXPECT_EQ(g.read<double>("x", {1237, 3}), x);
  EXPECT_EQ(g.read<std::uint16_t>("t", {777}), t);
  // A conversion (uint16 stored, uint32 asked) goes through H5Dread.
  const std::vector<std::uint32_t> t32 = g.read<std::uint32_t>("t", {777});
  for (std::size_t k = 0; k < t.size(); ++k) ASSERT_EQ(t32[k], t[k]);
  std::vector<double> rows(x.size(), 0.0);
  std::vector<int> seen(1237, 0);
  g.read_rows<double>("neg", {1237, 3}, [&](std::uint64_t first, std::uint64_t n, const double* in) {
    for (std::uint64_t k = 0; k < n; ++k) ++seen[first + k];
    std::memcpy(rows.data() + 3 * first, in, 3 * n * sizeof(double));
  });
  for (int s : seen) ASSERT_EQ(s, 1);
  for (std::size_t k = 0; k < x.size(); ++k) ASSERT_EQ(rows[k], -x[k]);
}

TEST(H5, DatasetsOfHdf5sFilterAreReadAndVerified) {
  // Written by HDF5's pipeline in 7-row chunks (the last one padded): read chunk by chunk.
  const fs::path p = temp_file("by_hdf5.h5");
  const std::vector<double> x = values(2 * 100, 2);
  {
    const hid_t f = H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    const hsize_t d[2] = {100, 2}, c[2] = {7, 2};
    const hid_t space = H5Screate_simple(2, d, nullptr);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 2, c);
    H5Pset_fletcher32(dcpl);
    const hid_t ds = H5Dcreate2(f, "x", H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, x.data());
    H5Dclose(ds);
    H5Pclose(dcpl);
    H5Sclose(space);
    H5Fclose(f);
  }
  const h5::File f = h5::File::open(p);
  EXPECT_EQ(f.read<double>("x", {100, 2}), x);
}

TEST(H5, ADamagedChunkIsRefusedByBothReaders) {
  const fs::path p = temp_file("damaged.h5");
  const std::vector<double> x = values(3 * 1237, 3);
  {
    h5::File f = h5::File::create(p, {.checksum = true, .chunk_bytes = 1000});
    f.write<double>("x", std::span<const double>(x), {1237, 3});
    f.close();
  }
  // One bit of chunk 17's data.
  haddr_t addr = 0;
  hsize_t size = 0;
  {
    const hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(f, "x", H5P_DEFAULT);
    const hid_t space = H5Dget_space(ds);
    hsize_t offset[2];
    unsigned mask = 0;
    ASSERT_GE(H5Dget_chunk_info(ds, space, 17, offset, &mask, &addr, &size), 0);
    H5Sclose(space);
    H5Dclose(ds);
    H5Fclose(f);
  }
  {
    std::fstream io(p, std::ios::binary | std::ios::in | std::ios::out);
    io.seekg(static_cast<std::streamoff>(addr + 100));
    char c = 0;
    io.read(&c, 1);
    c = static_cast<char>(c ^ 0x04);
    io.seekp(static_cast<std::streamoff>(addr + 100));
    io.write(&c, 1);
  }
  herr_t status = 0;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hdf5_read<double>(p, "x", H5T_NATIVE_DOUBLE, &status);
  EXPECT_LT(status, 0) << "HDF5's filter accepted the damaged chunk";
  const h5::File f = h5::File::open(p);
  try {
    f.read<double>("x", {1237, 3});
    ADD_FAILURE() << "the damaged chunk was accepted";
  } catch (const H5Error& e) {
    EXPECT_NE(std::string(e.what()).find("Fletcher32 checksum in chunk 17 of 31"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tangle

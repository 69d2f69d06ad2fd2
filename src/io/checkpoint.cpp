#include "io/checkpoint.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <hdf5.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <regex>
#include <string_view>
#include <type_traits>

#include "io/h5.hpp"

namespace tangle {

namespace fs = std::filesystem;

// A new field of these structs must be added to the checkpoint (write and load below).
static_assert(sizeof(KeyedHistory) == 112, "KeyedHistory changed: update io/checkpoint.cpp");
static_assert(sizeof(NarrowStats) == 8 * 8, "NarrowStats changed: update io/checkpoint.cpp");
static_assert(sizeof(SimParams) == 8 + 24 + 8 + 8 + 8, "SimParams changed: update io/checkpoint.cpp");

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string build_string() {
  return fmt::format("tangle (built {} {}, {} {}, HDF5 {}.{}.{})", __DATE__, __TIME__,
#if defined(__clang__)
                     "clang",
#else
                     "gcc",
#endif
                     __VERSION__, H5_VERS_MAJOR, H5_VERS_MINOR, H5_VERS_RELEASE);
}

std::string utc_now() {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

[[noreturn]] void bad(const fs::path& path, const std::string& what) {
  throw CheckpointError(fmt::format("{}: {}", path.string(), what));
}

// Room for n elements in v, on transparent huge pages where the kernel has them
// (MADV_HUGEPAGE on the untouched reservation). The arrays of a checkpoint are written
// once, right after their allocation: with 4 KiB pages that first touch is a page fault
// per 4 KiB, 2.7 to 5 s per GB on the paravirtualized VM of bench/RESULTS.md (0.1 to
// 2.2 s per GB on 2 MiB pages), more than the I/O. A hint: without THP nothing changes.
template <class T>
void reserve_huge(std::vector<T>& v, std::size_t n) {
  v.reserve(n);
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
  const std::uintptr_t a = (begin + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t e = (begin + v.capacity() * sizeof(T)) & ~(kHuge - 1);
  if (e > a) ::madvise(reinterpret_cast<void*>(a), e - a, MADV_HUGEPAGE);
}

// ---- per-particle fields, by element type ----

std::span<const double> doubles(const std::vector<Vec3>& v) {
  static_assert(sizeof(Vec3) == 3 * sizeof(double));
  return {v.empty() ? nullptr : v.front().data(), 3 * v.size()};
}

template <class T>
void write_field(const h5::Group& g, const char* name, const std::vector<T>& v) {
  if constexpr (std::is_same_v<T, Vec3>) {
    g.write<double>(name, doubles(v), {v.size(), 3});
  } else if constexpr (std::is_same_v<T, Quat>) {
    // (w, x, y, z), as in the snapshots; Eigen stores (x, y, z, w).
    g.write_rows<double>(name, {v.size(), 4}, [&](std::uint64_t first, std::uint64_t rows, double* out) {
      for (std::uint64_t k = 0; k < rows; ++k) {
        const Quat& q = v[first + k];
        out[4 * k] = q.w();
        out[4 * k + 1] = q.x();
        out[4 * k + 2] = q.y();
        out[4 * k + 3] = q.z();
      }
    });
  } else {
    g.write<T>(name, v);
  }
}

// Reads into out (resized to n; Eigen's fields are not initialized by the resize, so
// the only pass over their fresh memory is the copy from the file's chunks).
template <class T>
void read_field(const h5::Group& g, const char* name, std::size_t n, std::vector<T>& out) {
  reserve_huge(out, n);
  out.resize(n);
  if constexpr (std::is_same_v<T, Vec3>) {
    g.read_rows<double>(name, {n, 3}, [&](std::uint64_t first, std::uint64_t rows, const double* in) {
      std::memcpy(out[first].data(), in, rows * sizeof(Vec3));
    });
  } else if constexpr (std::is_same_v<T, Quat>) {
    g.read_rows<double>(name, {n, 4}, [&](std::uint64_t first, std::uint64_t rows, const double* in) {
      for (std::uint64_t k = 0; k < rows; ++k)
        out[first + k] = Quat(in[4 * k], in[4 * k + 1], in[4 * k + 2], in[4 * k + 3]);
    });
  } else {
    g.read_rows<T>(name, {n}, [&](std::uint64_t first, std::uint64_t rows, const T* in) {
      std::memcpy(out.data() + first, in, rows * sizeof(T));
    });
  }
}

// One column of the contact history, get(record) of every record: a 1-D dataset, or
// rows of 3 doubles for a Vec3. Written chunk by chunk from the records: no column copy.
template <class T, class Get>
void write_column(const h5::Group& g, const char* name, const std::vector<KeyedHistory>& hist, Get&& get) {
  using V = std::decay_t<decltype(get(hist.front()))>;
  if constexpr (std::is_same_v<V, Vec3>) {
    g.write_rows<double>(name, {hist.size(), 3}, [&](std::uint64_t first, std::uint64_t rows, double* out) {
      for (std::uint64_t k = 0; k < rows; ++k) std::memcpy(out + 3 * k, get(hist[first + k]).data(), sizeof(Vec3));
    });
  } else {
    g.write_rows<T>(name, {hist.size()}, [&](std::uint64_t first, std::uint64_t rows, T* out) {
      for (std::uint64_t k = 0; k < rows; ++k) out[k] = static_cast<T>(get(hist[first + k]));
    });
  }
}

// The inverse: set(record, value) for every record, chunk by chunk.
template <class T, class Set>
void read_column(const h5::Group& g, const char* name, std::vector<KeyedHistory>& hist, Set&& set) {
  if constexpr (std::is_same_v<T, Vec3>) {
    g.read_rows<double>(name, {hist.size(), 3}, [&](std::uint64_t first, std::uint64_t rows, const double* in) {
      for (std::uint64_t k = 0; k < rows; ++k) set(hist[first + k], Vec3(in[3 * k], in[3 * k + 1], in[3 * k + 2]));
    });
  } else {
    g.read_rows<T>(name, {hist.size()}, [&](std::uint64_t first, std::uint64_t rows, const T* in) {
      for (std::uint64_t k = 0; k < rows; ++k) set(hist[first + k], in[k]);
    });
  }
}

// The first k of [0, n) where ok(k) is false, n when there is none, on the OpenMP
// threads (ok must not throw): the checks of a 10^6 state, whose messages are then
// made for that row alone.
template <class Ok>
std::size_t first_failing(std::size_t n, Ok&& ok) {
  std::size_t first = n;
#pragma omp parallel for schedule(static) reduction(min : first) if (n >= 65536)
  for (std::size_t k = 0; k < n; ++k)
    if (!ok(k)) first = std::min(first, k);
  return first;
}

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

template <class T>
bool all_finite(const std::vector<T>& v) {
  if constexpr (std::is_same_v<T, Vec3>) {
    return first_failing(v.size(), [&](std::size_t k) { return finite(v[k]); }) == v.size();
  } else if constexpr (std::is_same_v<T, Quat>) {
    return first_failing(v.size(), [&](std::size_t k) { return v[k].coeffs().allFinite(); }) == v.size();
  }
  return true;
}

std::vector<double> vec3_array(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

Vec3 attr_vec3(const h5::Group& g, const char* name) {
  const std::vector<double> d = g.attr_doubles(name);
  if (d.size() != 3) g.fail("", fmt::format("attribute '{}' has {} values, expected 3", name, d.size()));
  return Vec3(d[0], d[1], d[2]);
}

// Every field of NarrowStats, once, for writing and reading.
template <class S, class F>
void visit_stats(S& s, F&& f) {
  f("sat_cached", s.sat_cached);
  f("sat_full", s.sat_full);
  f("face", s.face);  // absent before the face test: read as 0
  f("gjk", s.gjk);
  f("gjk_warm", s.gjk_warm);
  f("gjk_cold", s.gjk_cold);
  f("fallback", s.fallback);
  f("bed", s.bed);  // absent before the persistent beds: read as 0
}

// Everything a checkpoint holds, read and checked for internal consistency.
struct Loaded {
  CheckpointInfo info;
  ParticleStore store;
  std::vector<KeyedHistory> history;
  struct WallState {
    std::string name;
    Vec3 point, velocity;
    bool active;
  };
  std::vector<WallState> walls;
  double time = 0;
  std::uint64_t step_count = 0, rebuild_count = 0;
  NarrowStats stats;
  SimParams params;
  RunState run;
};

CheckpointInfo info_of(const h5::File& f, const fs::path& path) {
  if (!f.has_attr("format")) bad(path, "not a tangle checkpoint (no 'format' attribute)");
  const std::string format = f.attr_string("format");
  if (format != kCheckpointFormat)
    bad(path, fmt::format("not a tangle checkpoint (format '{}', expected '{}')", format, kCheckpointFormat));
  CheckpointInfo in;
  in.version = f.attr_i64("version");
  if (in.version < 1 || in.version > kCheckpointVersion)
    bad(path, fmt::format("checkpoint version {} is not supported (this build reads versions 1 to {})",
                          in.version, kCheckpointVersion));
  in.N = f.attr_u64("N");
  in.contacts = f.attr_u64("contacts");
  in.walls = f.attr_u64("walls");
  in.time = f.attr_double("time");
  in.step = f.attr_u64("step");
  in.phase = f.attr_string("phase");
  in.case_path = f.attr_string("case_path");
  in.case_text = f.read_string("case_text");
  in.build = f.attr_string("build");
  in.created = f.attr_string("created");
  return in;
}

// *reading: the seconds spent opening the file and reading the datasets of particles
// and history (the rest is checks and small attributes).
Loaded load(const fs::path& path, double* reading = nullptr) {
  Loaded L;
  const Clock::time_point t0 = Clock::now();
  double t_read = 0;
  try {
    const h5::File f = h5::File::open(path);
    L.info = info_of(f, path);
    const std::size_t n = L.info.N;

    const h5::Group p = f.group("particles");
#define TANGLE_READ_FIELD(T, name, ckpt) \
  if constexpr (ckpt) read_field(p, #name, n, L.store.name);
    TANGLE_PARTICLE_FIELDS(TANGLE_READ_FIELD)
#undef TANGLE_READ_FIELD
    t_read = seconds_since(t0);
    {
      // Fields not in the checkpoint: sized, and set where they have a meaning.
      reserve_huge(L.store.x_ref, n);
      reserve_huge(L.store.q_ref, n);
      L.store.x_ref.assign(L.store.x.begin(), L.store.x.end());
      L.store.q_ref.assign(L.store.q.begin(), L.store.q.end());
    }
#define TANGLE_CHECK_SIZE(T, name, ckpt) \
  if (L.store.name.size() != n) bad(path, fmt::format("particles/{}: {} rows, expected N = {}", #name, L.store.name.size(), n));
    TANGLE_PARTICLE_FIELDS(TANGLE_CHECK_SIZE)
#undef TANGLE_CHECK_SIZE
#define TANGLE_CHECK_FINITE(T, name, ckpt) \
  if (!all_finite(L.store.name)) bad(path, fmt::format("particles/{}: a value is not finite", #name));
    TANGLE_PARTICLE_FIELDS(TANGLE_CHECK_FINITE)
#undef TANGLE_CHECK_FINITE
    const std::uint64_t next_id = p.attr_u64("next_id");
    std::uint32_t max_id = 0;
    for (std::uint32_t id : L.store.id) max_id = std::max(max_id, id);
    if (n > 0 && next_id <= max_id)
      bad(path, fmt::format("particles: next_id {} is not above the largest id {}", next_id, max_id));
    L.store.next_id = static_cast<std::uint32_t>(next_id);
    reserve_huge(L.store.index_of_id, n == 0 ? 0 : static_cast<std::size_t>(max_id) + 1);
    L.store.index_of_id.assign(n == 0 ? 0 : static_cast<std::size_t>(max_id) + 1, ~0u);
    for (std::size_t k = 0; k < n; ++k) {
      std::uint32_t& slot = L.store.index_of_id[L.store.id[k]];
      if (slot != ~0u) bad(path, fmt::format("particles/id: id {} appears twice", L.store.id[k]));
      slot = static_cast<std::uint32_t>(k);
    }

    // Contact history, column by column into the records.
    const Clock::time_point t1 = Clock::now();
    const h5::Group h = f.group("history");
    const std::size_t m = L.info.contacts;
    reserve_huge(L.history, m);
    L.history.resize(m);
    read_column<std::uint32_t>(h, "id_a", L.history, [](KeyedHistory& r, std::uint32_t v) { r.id_a = v; });
    read_column<std::uint32_t>(h, "id_b", L.history, [](KeyedHistory& r, std::uint32_t v) { r.id_b = v; });
    read_column<std::uint16_t>(h, "pa", L.history, [](KeyedHistory& r, std::uint16_t v) { r.pa = v; });
    read_column<std::uint16_t>(h, "pb", L.history, [](KeyedHistory& r, std::uint16_t v) { r.pb = v; });
    read_column<Vec3>(h, "delta_t", L.history, [](KeyedHistory& r, const Vec3& v) { r.h.delta_t = v; });
    read_column<Vec3>(h, "n_prev", L.history, [](KeyedHistory& r, const Vec3& v) { r.h.n_prev = v; });
    read_column<Vec3>(h, "m_k", L.history, [](KeyedHistory& r, const Vec3& v) { r.h.m_k = v; });
    read_column<std::uint32_t>(h, "simplex", L.history, [](KeyedHistory& r, std::uint32_t v) { r.simplex = v; });
    read_column<std::uint8_t>(h, "active", L.history, [](KeyedHistory& r, std::uint8_t v) { r.active = v != 0; });
    // Version 1 has no twist column: the twist is m_k . n_prev (KeyedHistory::twist_value),
    // what version 1's build read from m_k at the next step.
    if (L.info.version >= 2)
      read_column<double>(h, "twist", L.history, [](KeyedHistory& r, double v) { r.twist = v; });
    // Versions 1 and 2 have no rho2 column: 0, "not known", which the first step of a
    // patch reads as "no shrink to scale the twisting spring by" (PatchTwist::rho2_prev).
    if (L.info.version >= 3)
      read_column<double>(h, "rho2", L.history, [](KeyedHistory& r, double v) { r.h.rho2 = v; });
    t_read += seconds_since(t1);
    auto known = [&](std::uint32_t id) {
      return id < L.store.index_of_id.size() && L.store.index_of_id[id] != ~0u;
    };
    auto names_known = [&](const KeyedHistory& r) {
      const bool wall = r.pb == ContactSet::kWallFlag;
      return known(r.id_a) && (wall ? r.id_b < L.info.walls : known(r.id_b));
    };
    auto values_finite = [](const KeyedHistory& r) {
      return finite(r.h.delta_t) && finite(r.h.n_prev) && finite(r.h.m_k) && std::isfinite(r.twist_value()) &&
             std::isfinite(r.h.rho2) && r.h.rho2 >= 0.0;
    };
    const std::size_t k = first_failing(m, [&](std::size_t j) {
      return names_known(L.history[j]) && values_finite(L.history[j]);
    });
    if (k < m && !names_known(L.history[k]))
      bad(path, fmt::format("history row {}: contact ({}, {}) names a particle or wall that does "
                            "not exist", k, L.history[k].id_a, L.history[k].id_b));
    if (k < m && std::isfinite(L.history[k].h.rho2) && L.history[k].h.rho2 < 0.0)
      bad(path, fmt::format("history row {}: rho2 = {} is negative (a patch's second moment)", k,
                            L.history[k].h.rho2));
    if (k < m) bad(path, fmt::format("history row {}: a value is not finite", k));

    // Walls.
    const h5::Group w = f.group("walls");
    L.walls.resize(L.info.walls);
    for (std::size_t k = 0; k < L.walls.size(); ++k) {
      const std::string key = std::to_string(k);
      if (!w.exists(key)) bad(path, fmt::format("walls/{}: missing ({} walls)", k, L.walls.size()));
      const h5::Group g = w.group(key);
      L.walls[k] = {g.attr_string("name"), attr_vec3(g, "point"), attr_vec3(g, "velocity"),
                    g.attr_i64("active") != 0};
    }

    // Clocks, counters, parameters.
    const h5::Group s = f.group("system");
    L.time = s.attr_double("time");
    L.step_count = s.attr_u64("step_count");
    L.rebuild_count = s.attr_u64("rebuild_count");
    visit_stats(L.stats, [&](const char* name, std::uint64_t& v) {
      const h5::Group ns = s.group("narrow_stats");
      const std::string_view later = name;  // counters older checkpoints lack
      v = (later == "face" || later == "bed") && !ns.has_attr(name) ? 0 : ns.attr_u64(name);
    });
    const h5::Group pr = f.group("params");
    L.params.dt = pr.attr_double("dt");
    L.params.gravity = attr_vec3(pr, "gravity");
    L.params.memory = pr.attr_i64("memory") != 0;
    // Files before the point model have no contact_model: the patch, all they could be.
    if (pr.has_attr("contact_model")) {
      const std::int64_t m = pr.attr_i64("contact_model");
      if (m != 0 && m != 1) bad(path, fmt::format("params: contact_model = {} is not 0 (patch) or 1 (point)", m));
      L.params.contact_model = m == 1 ? ContactModel::Point : ContactModel::Patch;
    }
    L.params.skin = pr.attr_double("skin");
    L.params.allow_large_dt = pr.attr_i64("allow_large_dt") != 0;
    if (!(L.params.dt > 0.0) || !std::isfinite(L.params.dt))
      bad(path, fmt::format("params: dt = {} is not a positive time step", L.params.dt));
    if (L.time != L.info.time || L.step_count != L.info.step)
      bad(path, "system/time or step_count disagrees with the root attributes");

    // The run state, field by field.
    const h5::Group r = f.group("run");
    L.run.visit([&](const char* name, auto& v) {
      using T = std::decay_t<decltype(v)>;
      // Versions 1-3 have no quiet_since: -1, no quiet spell yet (the stage's
      // rest window then starts at the next check).
      if (L.info.version < 4 && std::string_view(name) == "quiet_since") return;
      if constexpr (std::is_same_v<T, double>) v = r.attr_double(name);
      else if constexpr (std::is_same_v<T, std::uint64_t>) v = r.attr_u64(name);
      else if constexpr (std::is_same_v<T, std::int64_t>) v = r.attr_i64(name);
      else if constexpr (std::is_same_v<T, std::string>) v = r.attr_string(name);
      else if constexpr (std::is_same_v<T, std::vector<double>>) v = r.read<double>(name, {h5::kAny});
      else static_assert(!sizeof(T), "RunState field type not supported by the checkpoint");
    });
  } catch (const H5Error& e) {
    throw CheckpointError(fmt::format("unusable checkpoint: {}", e.what()));
  }
  if (reading) *reading = t_read;
  return L;
}

void fsync_path(const fs::path& p, bool directory) {
  const int fd = ::open(p.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) bad(p, "cannot open for fsync");
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0 && !directory) bad(p, "fsync failed");
}

// ckpt_<number>.h5 files of dir, highest number first.
std::vector<std::pair<std::uint64_t, fs::path>> checkpoint_files(const fs::path& dir) {
  static const std::regex re(R"(ckpt_(\d+)\.h5)");
  std::vector<std::pair<std::uint64_t, fs::path>> out;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    std::smatch mt;
    const std::string name = e.path().filename().string();
    if (e.is_regular_file(ec) && std::regex_match(name, mt, re))
      out.emplace_back(std::stoull(mt[1].str()), e.path());
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second > b.second;
  });
  return out;
}

}  // namespace

void write_checkpoint(const fs::path& path, const System& sys, const RunState& run,
                      const std::string& case_path, const std::string& case_text,
                      CheckpointTimes* times) {
  const fs::path tmp = fs::path(path.string() + ".tmp");
  CheckpointTimes tm;
  const Clock::time_point t0 = Clock::now();
  try {
    // System::history() with the room reserved (reserve_huge): its growth by doubling
    // would touch twice the memory on 4 KiB pages. The unused tail of the reservation
    // (pairs not in contact and without a simplex) is never touched: address space, not
    // memory.
    std::vector<KeyedHistory> hist;
    reserve_huge(hist, sys.contacts.pairs.size() + sys.contacts.walls.size());
    sys.contacts.collect_history(sys.store, hist);
    tm.gather = seconds_since(t0);
    const ParticleStore& st = sys.store;
    const std::size_t n = st.size();
    {
      h5::File f = h5::File::create(tmp, {.checksum = true});
      f.set_attr("format", kCheckpointFormat);
      f.set_attr("version", kCheckpointVersion);
      f.set_attr("build", build_string());
      f.set_attr("created", utc_now());
      f.set_attr("N", std::uint64_t{n});
      f.set_attr("contacts", std::uint64_t{hist.size()});
      f.set_attr("walls", std::uint64_t{sys.walls.size()});
      f.set_attr("time", sys.time);
      f.set_attr("step", sys.step_count);
      f.set_attr("phase", phase_name(static_cast<Phase>(run.phase)));
      f.set_attr("case_path", case_path);
      f.write_string("case_text", case_text);
      {
        const h5::Group p = f.create_group("particles");
        p.set_attr("next_id", std::uint64_t{st.next_id});
#define TANGLE_WRITE_FIELD(T, name, ckpt) \
  if constexpr (ckpt) write_field(p, #name, st.name);
        TANGLE_PARTICLE_FIELDS(TANGLE_WRITE_FIELD)
#undef TANGLE_WRITE_FIELD
      }
      {
        const h5::Group h = f.create_group("history");
        write_column<std::uint32_t>(h, "id_a", hist, [](const KeyedHistory& r) { return r.id_a; });
        write_column<std::uint32_t>(h, "id_b", hist, [](const KeyedHistory& r) { return r.id_b; });
        write_column<std::uint16_t>(h, "pa", hist, [](const KeyedHistory& r) { return r.pa; });
        write_column<std::uint16_t>(h, "pb", hist, [](const KeyedHistory& r) { return r.pb; });
        write_column<Vec3>(h, "delta_t", hist, [](const KeyedHistory& r) -> const Vec3& { return r.h.delta_t; });
        write_column<Vec3>(h, "n_prev", hist, [](const KeyedHistory& r) -> const Vec3& { return r.h.n_prev; });
        write_column<Vec3>(h, "m_k", hist, [](const KeyedHistory& r) -> const Vec3& { return r.h.m_k; });
        write_column<std::uint32_t>(h, "simplex", hist, [](const KeyedHistory& r) { return r.simplex; });
        write_column<std::uint8_t>(h, "active", hist, [](const KeyedHistory& r) { return r.active ? 1 : 0; });
        write_column<double>(h, "twist", hist, [](const KeyedHistory& r) { return r.twist_value(); });
        write_column<double>(h, "rho2", hist, [](const KeyedHistory& r) { return r.h.rho2; });
      }
      {
        const h5::Group w = f.create_group("walls");
        for (std::size_t k = 0; k < sys.walls.size(); ++k) {
          const Wall& wall = sys.walls[k];
          const h5::Group g = w.create_group(std::to_string(k));
          g.set_attr("name", wall.name);
          g.set_attr("point", std::span<const double>(vec3_array(wall.point)));
          g.set_attr("velocity", std::span<const double>(vec3_array(wall.velocity)));
          g.set_attr("active", std::int64_t{wall.active ? 1 : 0});
        }
      }
      {
        const h5::Group s = f.create_group("system");
        s.set_attr("time", sys.time);
        s.set_attr("step_count", sys.step_count);
        s.set_attr("rebuild_count", sys.rebuild_count);
        const h5::Group ns = s.create_group("narrow_stats");
        visit_stats(sys.narrow_stats, [&](const char* name, std::uint64_t v) { ns.set_attr(name, v); });
        const h5::Group pr = f.create_group("params");
        pr.set_attr("dt", sys.params.dt);
        pr.set_attr("gravity", std::span<const double>(vec3_array(sys.params.gravity)));
        pr.set_attr("memory", std::int64_t{sys.params.memory ? 1 : 0});
        pr.set_attr("contact_model", std::int64_t{sys.params.contact_model == ContactModel::Point ? 1 : 0});
        pr.set_attr("skin", sys.params.skin);
        pr.set_attr("allow_large_dt", std::int64_t{sys.params.allow_large_dt ? 1 : 0});
      }
      {
        const h5::Group r = f.create_group("run");
        run.visit([&](const char* name, const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::vector<double>>) r.write<double>(name, v);
          else if constexpr (std::is_same_v<T, double> || std::is_same_v<T, std::uint64_t> ||
                             std::is_same_v<T, std::int64_t> || std::is_same_v<T, std::string>)
            r.set_attr(name, v);
          else static_assert(!sizeof(T), "RunState field type not supported by the checkpoint");
        });
      }
      f.flush();
      f.close();
    }
    tm.hdf5 = seconds_since(t0) - tm.gather;
    fsync_path(tmp, false);
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) bad(path, fmt::format("cannot rename {} into place: {}", tmp.string(), ec.message()));
    const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
    fsync_path(dir, true);
    tm.total = seconds_since(t0);
    tm.fsync = tm.total - tm.gather - tm.hdf5;
    if (times) *times = tm;
  } catch (const H5Error& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw CheckpointError(fmt::format("cannot write the checkpoint: {}", e.what()));
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

CheckpointInfo read_checkpoint_info(const fs::path& path) {
  try {
    const h5::File f = h5::File::open(path);
    return info_of(f, path);
  } catch (const H5Error& e) {
    throw CheckpointError(fmt::format("unusable checkpoint: {}", e.what()));
  }
}

std::vector<KeyedHistory> read_checkpoint(const fs::path& path, System& sys, RunState& run,
                                          CheckpointTimes* times) {
  const Clock::time_point t0 = Clock::now();
  double t_read = 0;
  Loaded L = load(path, &t_read);
  // Against the System built from the case: types, walls, pieces.
  if (L.walls.size() != sys.walls.size())
    bad(path, fmt::format("{} walls in the checkpoint, {} in the case", L.walls.size(), sys.walls.size()));
  for (std::size_t k = 0; k < L.walls.size(); ++k)
    if (L.walls[k].name != sys.walls[k].name)
      bad(path, fmt::format("wall {} is '{}' in the checkpoint, '{}' in the case", k, L.walls[k].name,
                            sys.walls[k].name));
  const std::size_t n = L.store.size();
  if (const std::size_t k = first_failing(n, [&](std::size_t j) { return L.store.type[j] < sys.types.size(); });
      k < n)
    bad(path, fmt::format("particle id {} has type {}; the case defines {} types", L.store.id[k],
                          L.store.type[k], sys.types.size()));
  auto pieces_of = [&](std::uint32_t id) { return sys.types[L.store.type[L.store.index_of_id[id]]].pieces.size(); };
  const std::size_t m = L.history.size();
  if (const std::size_t k = first_failing(m, [&](std::size_t j) {
        const KeyedHistory& h = L.history[j];
        const bool wall = h.pb == ContactSet::kWallFlag;
        return h.pa < pieces_of(h.id_a) && (wall || h.pb < pieces_of(h.id_b));
      });
      k < m) {
    const KeyedHistory& h = L.history[k];
    bad(path, fmt::format("history row {}: piece ({}, {}) out of range for contact ({}, {})", k, h.pa,
                          h.pb, h.id_a, h.id_b));
  }

  // Commit: nothing below throws.
  sys.store = std::move(L.store);
  for (std::size_t k = 0; k < L.walls.size(); ++k) {
    sys.walls[k].point = L.walls[k].point;
    sys.walls[k].velocity = L.walls[k].velocity;
    sys.walls[k].active = L.walls[k].active;
  }
  sys.time = L.time;
  sys.step_count = L.step_count;
  sys.rebuild_count = L.rebuild_count;
  sys.narrow_stats = L.stats;
  sys.params = L.params;
  // The lists refer to the old store's indices: prepare() rebuilds them from the carry.
  sys.contacts = ContactSet{};
  run = std::move(L.run);
  if (times) {
    *times = CheckpointTimes{};
    times->total = seconds_since(t0);
    times->hdf5 = t_read;
    times->check = times->total - t_read;
  }
  return std::move(L.history);
}

fs::path latest_valid_checkpoint(const fs::path& dir) {
  for (const auto& [num, p] : checkpoint_files(dir)) {
    try {
      load(p);
      return p;
    } catch (const CheckpointError&) {
    }
  }
  return {};
}

void prune_checkpoints(const fs::path& dir, std::size_t keep) {
  std::error_code ec;
  static const std::regex tmp_re(R"(ckpt_\d+\.h5\.tmp)");
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
    if (std::regex_match(e.path().filename().string(), tmp_re)) fs::remove(e.path(), ec);
  if (keep == 0) return;
  const auto files = checkpoint_files(dir);
  for (std::size_t k = keep; k < files.size(); ++k) fs::remove(files[k].second, ec);
}

std::string describe_h5(const fs::path& path) {
  const h5::File f = h5::File::open(path);
  const std::string format = f.has_attr("format") ? f.attr_string("format") : "";
  std::string s;
  if (format == kCheckpointFormat) {
    const CheckpointInfo in = read_checkpoint_info(path);
    s += fmt::format("file      {}\n", path.string());
    s += fmt::format("format    {} version {}\n", format, in.version);
    s += fmt::format("case      {} ({})\n", fs::path(in.case_path).stem().string(), in.case_path);
    s += fmt::format("phase     {}\n", in.phase);
    s += fmt::format("N         {}\n", in.N);
    s += fmt::format("contacts  {} history records\n", in.contacts);
    s += fmt::format("sim_time  {:.9g} s\n", in.time);
    s += fmt::format("step      {}\n", in.step);
    s += fmt::format("written   {} by {}\n", in.created, in.build);
    return s;
  }
  if (format == "tangle-snapshot") {
    s += fmt::format("file      {}\n", path.string());
    s += fmt::format("format    {} version {}\n", format, f.attr_i64("version"));
    s += fmt::format("case      {}\n", f.attr_string("case"));
    s += fmt::format("phase     {}\n", f.attr_string("phase"));
    const std::string label = f.attr_string("label");
    if (!label.empty()) s += fmt::format("label     {}\n", label);
    s += fmt::format("N         {}\n", f.attr_u64("N"));
    if (f.exists("contacts/fn")) s += fmt::format("contacts  {} (with the contact network)\n", f.shape("contacts/fn")[0]);
    s += fmt::format("t         {:.9g} s\n", f.attr_double("t"));
    s += fmt::format("sim_time  {:.9g} s\n", f.attr_double("sim_time"));
    s += fmt::format("step      {}\n", f.attr_u64("step"));
    return s;
  }
  throw CheckpointError(fmt::format("{}: neither a tangle snapshot nor a checkpoint (format '{}')",
                                    path.string(), format));
}

}  // namespace tangle

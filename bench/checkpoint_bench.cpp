// Checkpoint write and read-back at 10^6 particles (issue 5: "a checkpoint of 10^6
// crosses written in under 5 s and read back in under 5 s").
//
//   checkpoint_bench [--shape sphere|cross|both] [--n 10000|100000|1000000]
//                    [--reps R] [--dir DIR] [--quick] [--keep] [--no-thp]
//
// For every shape one packing of bench_packings.hpp is built (or its 10^4 base loaded
// from TANGLE_BENCH_CACHE and tiled), its lists rebuilt (System::prepare, as
// scaling_bench), then R times: write_checkpoint to DIR/ckpt_000001.h5 (atomic: .tmp,
// fsync, rename, fsync of DIR), read_checkpoint with the file's pages dropped from the
// page cache first ("cold": posix_fadvise DONTNEED, which needs no root for clean pages;
// the share still resident is printed) and read_checkpoint again at once ("warm").
// Printed: min and median of each, the phases of the median write and read
// (CheckpointTimes), the file size and bytes per particle; the read-back store, walls,
// clocks, RunState and contact history are compared bit for bit with what was written
// (exit status 1 when they differ).
//
// The System read into is the case alone (types, walls, materials, params of the
// packing, no particles), as a restart builds it from the case text: one copy of the
// state plus the read-back store and history are in memory, not two Systems.
//
// It is a separate program, not a mode of scaling_bench: it shares only the packings
// (bench_packings.hpp), and scaling_bench's operator new counter and stepping loop have
// nothing to do here.
//
// --quick: the CI version, 10^4 barely relaxed particles of each shape, 2 repetitions.
// --no-thp: transparent huge pages off for this process (prctl PR_SET_THP_DISABLE), as
// on a kernel without them: the checkpoint's fresh arrays on 4 KiB pages.
// DIR defaults to $TMPDIR/tangle_checkpoint_bench_<pid> (it is created; the file is
// removed at the end unless --keep).
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench_packings.hpp"
#include "io/checkpoint.hpp"

namespace {

using namespace tangle;
using bench::Shape;
namespace fs = std::filesystem;

struct Options {
  std::vector<Shape> shapes{Shape::Cross, Shape::Sphere};
  std::size_t n = 1000000;
  int reps = 5;
  fs::path dir = fs::temp_directory_path() / ("tangle_checkpoint_bench_" + std::to_string(::getpid()));
  bool quick = false;
  bool keep = false;
  bool no_thp = false;
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "checkpoint_bench: %s\nusage: checkpoint_bench [--shape sphere|cross|both] "
               "[--n 10000|100000|1000000] [--reps R] [--dir DIR] [--quick] [--keep] [--no-thp]\n",
               why);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    auto value = [&]() -> std::string {
      if (k + 1 >= argc) usage(("missing value after " + a).c_str());
      return argv[++k];
    };
    if (a == "--shape") {
      const std::string v = value();
      if (v == "sphere") o.shapes = {Shape::Sphere};
      else if (v == "cross") o.shapes = {Shape::Cross};
      else if (v == "both") o.shapes = {Shape::Cross, Shape::Sphere};
      else usage(("unknown shape " + v).c_str());
    } else if (a == "--n") {
      o.n = std::strtoull(value().c_str(), nullptr, 10);
    } else if (a == "--reps") {
      o.reps = std::max(1, std::atoi(value().c_str()));
    } else if (a == "--dir") {
      o.dir = value();
    } else if (a == "--quick") {
      o.quick = true;
      o.n = bench::kBase;
      o.reps = 2;
    } else if (a == "--keep") {
      o.keep = true;
    } else if (a == "--no-thp") {
      o.no_thp = true;
    } else {
      usage(("unknown option " + a).c_str());
    }
  }
  return o;
}

// A restart's RunState: every field set, x_open with one value per particle.
RunState sample_run_state(std::size_t n) {
  RunState r;
  r.phase = static_cast<std::int64_t>(Phase::Run);
  r.phase_start = 0.125;
  r.t_open = 0.1 / 3.0;
  r.poured = static_cast<std::uint64_t>(n);
  r.snapshots = 4;
  r.checkpoints = 9;
  std::mt19937_64 g(42);
  std::ostringstream os;
  os << g;
  r.rng = os.str();
  r.x_open.resize(n);
  for (std::size_t k = 0; k < n; ++k) r.x_open[k] = 1e-3 * static_cast<double>(k);
  return r;
}

// The case without its state, as a restart builds it from the case text.
System case_of(const System& s) {
  System c;
  c.params = s.params;
  c.types = s.types;
  c.walls = s.walls;
  c.particle_particle = s.particle_particle;
  c.particle_wall = s.particle_wall;
  return c;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// What differs between the written state and the read-back one ("" when nothing).
std::string differences(const System& src, const RunState& run, const System& dst, const RunState& back,
                        const std::vector<KeyedHistory>& carry) {
  std::string d;
  auto note = [&](bool same, const char* what) {
    if (!same) d += std::string(d.empty() ? "" : ", ") + what;
  };
#define TANGLE_CMP(T, name, ckpt) \
  if constexpr (ckpt) note(same_bits(src.store.name, dst.store.name), "store." #name);
  TANGLE_PARTICLE_FIELDS(TANGLE_CMP)
#undef TANGLE_CMP
  note(src.store.index_of_id == dst.store.index_of_id && src.store.next_id == dst.store.next_id,
       "store.index_of_id");
  bool walls = src.walls.size() == dst.walls.size();
  for (std::size_t k = 0; walls && k < src.walls.size(); ++k)
    walls = src.walls[k].point == dst.walls[k].point && src.walls[k].velocity == dst.walls[k].velocity &&
            src.walls[k].active == dst.walls[k].active;
  note(walls, "walls");
  note(std::memcmp(&src.time, &dst.time, sizeof(double)) == 0 && src.step_count == dst.step_count &&
           src.rebuild_count == dst.rebuild_count,
       "clocks");
  note(std::memcmp(&src.narrow_stats, &dst.narrow_stats, sizeof(NarrowStats)) == 0, "narrow_stats");
  note(src.params.dt == dst.params.dt && src.params.gravity == dst.params.gravity &&
           src.params.memory == dst.params.memory && src.params.skin == dst.params.skin,
       "params");
  note(run.phase == back.phase && run.rng == back.rng && same_bits(run.x_open, back.x_open) &&
           run.poured == back.poured && run.t_open == back.t_open,
       "run state");
  const std::vector<KeyedHistory> hist = src.history();
  bool h = hist.size() == carry.size();
  for (std::size_t k = 0; h && k < hist.size(); ++k) {
    const KeyedHistory &x = hist[k], &y = carry[k];
    h = x.id_a == y.id_a && x.id_b == y.id_b && x.pa == y.pa && x.pb == y.pb && x.simplex == y.simplex &&
        x.active == y.active && std::memcmp(&x.h, &y.h, sizeof(ContactHistory)) == 0;
  }
  note(h, "contact history");
  return d;
}

// Drops the file's pages from the page cache; returns the share still resident.
double drop_from_cache(const fs::path& p) {
  const int fd = ::open(p.c_str(), O_RDONLY);
  if (fd < 0) return -1.0;
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
  struct stat st {};
  double resident = -1.0;
  if (::fstat(fd, &st) == 0 && st.st_size > 0) {
    void* m = ::mmap(nullptr, static_cast<std::size_t>(st.st_size), PROT_READ, MAP_SHARED, fd, 0);
    if (m != MAP_FAILED) {
      const long page = ::sysconf(_SC_PAGESIZE);
      std::vector<unsigned char> v((static_cast<std::size_t>(st.st_size) + page - 1) / page);
      if (::mincore(m, static_cast<std::size_t>(st.st_size), v.data()) == 0)
        resident = static_cast<double>(std::count_if(v.begin(), v.end(), [](unsigned char c) { return c & 1; })) /
                   static_cast<double>(v.size());
      ::munmap(m, static_cast<std::size_t>(st.st_size));
    }
  }
  ::close(fd);
  return resident;
}

// The sample whose total is the median one (the lower median for an even count).
const CheckpointTimes& median_sample(const std::vector<CheckpointTimes>& t) {
  std::vector<std::size_t> k(t.size());
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = i;
  std::sort(k.begin(), k.end(), [&](std::size_t a, std::size_t b) { return t[a].total < t[b].total; });
  return t[k[(k.size() - 1) / 2]];
}

double min_total(const std::vector<CheckpointTimes>& t) {
  double m = 1e300;
  for (const CheckpointTimes& x : t) m = std::min(m, x.total);
  return m;
}
double median_total(const std::vector<CheckpointTimes>& t) { return median_sample(t).total; }

double load_average() {
  double l[1] = {0.0};
  return ::getloadavg(l, 1) == 1 ? l[0] : -1.0;
}

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  if (opt.no_thp && ::prctl(PR_SET_THP_DISABLE, 1, 0, 0, 0) != 0) std::perror("prctl(PR_SET_THP_DISABLE)");
  std::error_code ec;
  fs::create_directories(opt.dir, ec);
  const fs::path path = opt.dir / "ckpt_000001.h5";
  bool ok = true;
  std::printf("# checkpoint_bench: %d repetitions, file %s%s\n", opt.reps, path.c_str(),
              opt.no_thp ? ", transparent huge pages off" : "");
  std::printf("%-7s %8s %9s %9s %7s | %-14s %-14s %-14s | %s\n", "shape", "N", "contacts", "MB", "B/part",
              "write min/med", "read cold", "read warm", "read-back");
  for (Shape shape : opt.shapes) {
    std::unique_ptr<bench::Packing> pk =
        opt.quick ? bench::make_quick_packing(shape, opt.n) : bench::make_packing(shape, opt.n);
    bench::report(*pk);
    System& sys = pk->sys;
    sys.prepare({}, /*forces_valid=*/true);
    const std::size_t n = sys.store.size();
    const std::size_t records = sys.history().size();
    const RunState run = sample_run_state(n);
    const std::string case_text = "# checkpoint_bench: " + pk->how + "\n";

    std::vector<CheckpointTimes> writes, cold, warm;
    std::vector<double> resident;
    std::string diff;
    double load0 = load_average();
    for (int r = 0; r < opt.reps; ++r) {
      CheckpointTimes w;
      write_checkpoint(path, sys, run, "checkpoint_bench.toml", case_text, &w);
      writes.push_back(w);
      resident.push_back(drop_from_cache(path));
      for (int pass = 0; pass < 2; ++pass) {
        System dst = case_of(sys);
        RunState back;
        CheckpointTimes t;
        const std::vector<KeyedHistory> carry = read_checkpoint(path, dst, back, &t);
        (pass == 0 ? cold : warm).push_back(t);
        if (r == opt.reps - 1 && pass == 1) diff = differences(sys, run, dst, back, carry);
      }
    }
    const double mb = static_cast<double>(fs::file_size(path)) / 1e6;
    std::printf("%-7s %8zu %9zu %9.1f %7.0f | %5.2f / %5.2f  %5.2f / %5.2f  %5.2f / %5.2f  | %s\n",
                bench::shape_name(shape), n, records, mb, 1e6 * mb / static_cast<double>(n),
                min_total(writes), median_total(writes), min_total(cold), median_total(cold),
                min_total(warm), median_total(warm),
                diff.empty() ? "same bits" : ("DIFFERS: " + diff).c_str());
    const CheckpointTimes& mw = median_sample(writes);
    const CheckpointTimes& mc = median_sample(cold);
    const CheckpointTimes& mh = median_sample(warm);
    std::printf("#   median write %.2f s: gather %.2f, HDF5 %.2f, fsync + rename %.2f\n", mw.total, mw.gather,
                mw.hdf5, mw.fsync);
    std::printf("#   median read  %.2f s cold (HDF5 %.2f, checks %.2f), %.2f s warm (HDF5 %.2f, checks %.2f)\n",
                mc.total, mc.hdf5, mc.check, mh.total, mh.hdf5, mh.check);
    std::printf("#   page cache after the drop: %.0f %% of the file resident (max over repetitions); "
                "load average %.2f before, %.2f after\n",
                100.0 * *std::max_element(resident.begin(), resident.end()), load0, load_average());
    std::fflush(stdout);
    ok = ok && diff.empty();
  }
  if (!opt.keep) {
    fs::remove(path, ec);
    fs::remove(opt.dir, ec);  // only when empty
  }
  return ok ? 0 : 1;
}

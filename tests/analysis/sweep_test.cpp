// Sweep files: parsing, the grid's expansion into runs, the table of results.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "analysis/sweep.hpp"
#include "io/case_file.hpp"

using namespace tangle::analysis;

TEST(Sweep, ParsesAndExpandsTheGrid) {
  const SweepSpec s = parse_sweep(R"(
base = "../cases/crosses_demo.toml"
out = "out/here"
jobs = 3
threads = 2
seeds = [1, 2]
[grid]
L0 = [0.04, 0.08]
N = [300, 600, 900]
[set]
"run.t_max" = 2
"simulation.memory" = false
[analyze]
pixel = 0.5e-3
network = "final"
)", "/tmp/sw/sweeps/a.toml");
  EXPECT_EQ(s.base, std::filesystem::path("/tmp/sw/cases/crosses_demo.toml"));
  EXPECT_EQ(s.out, std::filesystem::path("/tmp/sw/sweeps/out/here"));
  EXPECT_EQ(s.jobs, 3);
  EXPECT_EQ(s.threads, 2);
  EXPECT_DOUBLE_EQ(s.analyze.deposit.pixel, 0.5e-3);
  EXPECT_EQ(s.analyze.network, "final");
  ASSERT_EQ(s.sets.size(), 2u);
  EXPECT_EQ(s.sets[0], "run.t_max=2");
  EXPECT_EQ(s.sets[1], "simulation.memory=false");
  const std::vector<SweepRun> runs = expand_sweep(s);
  ASSERT_EQ(runs.size(), 12u);
  EXPECT_EQ(runs[0].cell, "L0=0.04_N=300");
  EXPECT_EQ(runs[0].seed, 1);
  EXPECT_EQ(runs[1].seed, 2);
  EXPECT_EQ(runs[2].cell, "L0=0.04_N=600");
  EXPECT_EQ(runs[11].cell, "L0=0.08_N=900");
  EXPECT_EQ(runs[11].dir, std::filesystem::path("/tmp/sw/sweeps/out/here/L0=0.08_N=900/seed_2"));
  const std::vector<std::string> want{"run.t_max=2", "simulation.memory=false", "gate.x=0.08", "fill.length=0.08",
                                      "fill.count=900", "simulation.seed=2"};
  EXPECT_EQ(runs[11].sets, want);
}

TEST(Sweep, FloatsStayFloats) {
  const SweepSpec s = parse_sweep("base = \"b.toml\"\n[grid]\nH0 = [0.1, 2.0]\n", "/x/s.toml");
  const auto runs = expand_sweep(s);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[1].sets.back(), "simulation.seed=1");
  EXPECT_EQ(runs[1].sets[0], "fill.height=2.0");
}

TEST(Sweep, NoGridIsOneCell) {
  const SweepSpec s = parse_sweep("base = \"b.toml\"\nseeds = [4, 5, 6]\n", "/x/s.toml");
  const auto runs = expand_sweep(s);
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[0].cell, "base");
  EXPECT_EQ(runs[2].seed, 6);
}

TEST(Sweep, ErrorsNameTheKey) {
  auto msg = [](const std::string& text) {
    try {
      parse_sweep(text, "/x/s.toml");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(msg("jobs = 2\n").find("base: required"), std::string::npos);
  EXPECT_NE(msg("base = \"b\"\nfoo = 1\n").find("foo: unknown key"), std::string::npos);
  EXPECT_NE(msg("base = \"b\"\n[grid]\nL0 = 0.1\n").find("grid.L0: expected a non-empty array"), std::string::npos);
  EXPECT_NE(msg("base = \"b\"\n[analyze]\npixel = -1\n").find("analyze.pixel"), std::string::npos);
  EXPECT_NE(msg("base = \"b\"\nseeds = [1.5]\n").find("seeds"), std::string::npos);
}

TEST(Sweep, TableFromSummariesAndAnalyses) {
  const auto root = std::filesystem::temp_directory_path() / "tangle_sweep_table";
  std::filesystem::remove_all(root);
  SweepSpec s = parse_sweep("base = \"b.toml\"\nout = \"o\"\nseeds = [1, 2, 3]\n[grid]\nL0 = [0.04]\n",
                            root / "s.toml");
  const auto runs = expand_sweep(s);
  std::filesystem::create_directories(runs[0].dir);
  std::ofstream(runs[0].dir / "analysis.json")
      << R"({"N": 100, "deposit": {"regime": "collapsed", "L0": 0.04, "H0": 0.1, "a": 2.5, "runout": 1.5},
            "network": {"coordination_points": 12.5, "weight_share": {"side": 0.01}}})";
  std::filesystem::create_directories(runs[1].dir);
  std::ofstream(runs[1].dir / "summary.json") << R"({"N": 100, "regime": "stable", "L0": 0.04, "H0": 0.1, "L_inf": 0.05})";
  EXPECT_EQ(write_sweep_table(s, runs), 3u);
  std::ifstream in(s.out / "sweep.csv");
  std::string header, r0, r1, r2;
  std::getline(in, header);
  std::getline(in, r0);
  std::getline(in, r1);
  std::getline(in, r2);
  EXPECT_EQ(header.rfind("cell,seed,grid_L0,status,regime,N,L0,H0,a,", 0), 0u) << header;
  EXPECT_EQ(r0.rfind("L0=0.04,1,0.04,analysed,collapsed,100,0.04,0.1,2.5,,,1.5,", 0), 0u) << r0;
  EXPECT_NE(r0.find(",12.5,"), std::string::npos);
  EXPECT_EQ(r1.rfind("L0=0.04,2,0.04,ran,stable,100,0.04,0.1,2.5,0.05,,0.25,", 0), 0u) << r1;
  EXPECT_EQ(r2.rfind("L0=0.04,3,0.04,pending,", 0), 0u) << r2;
  std::filesystem::remove_all(root);
}

// Every sweep shipped in data/sweeps expands, and every run of it is a case that loads:
// its base with the grid's and the set's overrides and its seed.
TEST(Sweep, EveryShippedSweepsRunsLoad) {
  const char* env = std::getenv("TANGLE_SOURCE_DIR");
  const std::filesystem::path src = env ? std::filesystem::path(env) : std::filesystem::path(TANGLE_SOURCE_DIR_DEFAULT);
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(src / "data" / "sweeps")) {
    if (e.path().extension() != ".toml") continue;
    const SweepSpec s = load_sweep(e.path());
    const std::vector<SweepRun> runs = expand_sweep(s);
    EXPECT_FALSE(runs.empty()) << e.path();
    for (const SweepRun& r : runs)
      EXPECT_NO_THROW(tangle::load_case(s.base.string(), r.sets)) << e.path() << " " << r.cell;
    ++files;
  }
  EXPECT_GE(files, 3);
}

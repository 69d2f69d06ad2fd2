// Case files: every shipped case loads; bad input stops with the file, the line and
// what was expected (DESIGN.md decision 7).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "io/case_file.hpp"

namespace tangle {
namespace {

namespace fs = std::filesystem;

fs::path source_dir() {
  const char* s = std::getenv("TANGLE_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(TANGLE_SOURCE_DIR_DEFAULT);
}

const char* kValid = R"([simulation]
dt = 2.5e-6

[[particles]]
name = "bead"
shape = "sphere"
radius = 1.5e-3
density = 2500.0

[materials.particle_particle]
kn = 4.5e5
en = 0.85
kt = 300.0
gamma_t = 1000.0
mu = 0.46

[materials.particle_wall]
en = 0.7
et = 0.5
delta_max = 1.5e-5
v_max = 1.0
mu = 0.62

[gate]
x = 0.04

[fill]
type = "bead"
count = 10
)";

std::string write_case(const std::string& text, const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("tangle_case_test_" + name + ".toml");
  std::ofstream(p) << text;
  return p.string();
}

// Loads `text` and returns the error message, or "" if it loaded.
std::string error_of(const std::string& text, const std::string& name) {
  try {
    load_case(write_case(text, name));
  } catch (const CaseError& e) {
    return e.what();
  }
  return "";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  return s.replace(p, from.size(), to);
}

TEST(CaseFile, ValidCaseLoadsWithDefaults) {
  const CaseConfig c = load_case(write_case(kValid, "valid"));
  EXPECT_DOUBLE_EQ(c.sim.dt, 2.5e-6);
  EXPECT_TRUE(c.sim.memory);
  EXPECT_EQ(c.sim.contact_model, ContactModel::Patch);
  EXPECT_EQ(c.sim.gravity, Vec3(0, 0, -9.81));
  ASSERT_EQ(c.types.size(), 1u);
  EXPECT_FALSE(c.particle_particle.from_procedure);
  EXPECT_DOUBLE_EQ(c.particle_particle.gamma_t, 1000.0);
  EXPECT_TRUE(c.particle_wall.from_procedure);
  EXPECT_DOUBLE_EQ(c.box_length, 0.64);  // Fig. 4a box by default
  EXPECT_EQ(c.gate, GateMotion::Instant);
  EXPECT_DOUBLE_EQ(c.fill_length, 0.04);  // the column fills up to the gate
  EXPECT_DOUBLE_EQ(c.gate_acceleration, 43.0);
}

TEST(CaseFile, UnknownKeyNamesFileLineAndKey) {
  const std::string e = error_of(replace(kValid, "dt = 2.5e-6", "dt = 2.5e-6\ndtt = 1"), "unknown");
  EXPECT_NE(e.find("tangle_case_test_unknown.toml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'simulation.dtt'"), std::string::npos) << e;
}

TEST(CaseFile, MissingRequiredKey) {
  const std::string e = error_of(replace(kValid, "count = 10\n", ""), "missing");
  EXPECT_NE(e.find("fill.count"), std::string::npos) << e;
  EXPECT_NE(e.find("required key is missing"), std::string::npos) << e;
}

TEST(CaseFile, BadValuesSayWhatWasExpected) {
  std::string e = error_of(replace(kValid, "en = 0.85", "en = 1.5"), "range");
  EXPECT_NE(e.find("tangle_case_test_range.toml:12:"), std::string::npos) << e;
  EXPECT_NE(e.find("materials.particle_particle.en"), std::string::npos) << e;
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  e = error_of(replace(kValid, "dt = 2.5e-6", "dt = \"fast\""), "type");
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
  e = error_of(replace(kValid, "shape = \"sphere\"", "shape = \"blob\""), "enum");
  EXPECT_NE(e.find("\"blob\" is not one of"), std::string::npos) << e;
  e = error_of(replace(kValid, "type = \"bead\"", "type = \"grain\""), "ref");
  EXPECT_NE(e.find("no [[particles]] type named \"grain\""), std::string::npos) << e;
  e = error_of(replace(kValid, "kn = 4.5e5", "kn = 4.5e5\ndelta_max = 1e-5"), "both");
  EXPECT_NE(e.find("not both"), std::string::npos) << e;
  e = error_of(replace(kValid, "x = 0.04", "x = 0.04\nmotion = \"slow\""), "motion");
  EXPECT_NE(e.find("gate.motion"), std::string::npos) << e;
  e = error_of(replace(kValid, "dt = 2.5e-6", "dt = 2.5e-6\ncontact_model = \"flat\""), "model");
  EXPECT_NE(e.find("tangle_case_test_model.toml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("simulation.contact_model"), std::string::npos) << e;
  EXPECT_NE(e.find("\"flat\" is not one of"), std::string::npos) << e;
}

// [settle] and [run] rest_window: 0.05 s unless given, 0 allowed (the old single
// check), a negative window refused with its key.
TEST(CaseFile, SettleRestWindow) {
  EXPECT_DOUBLE_EQ(load_case(write_case(kValid, "window_default")).settle_rest_window, 0.05);
  const std::string t = kValid + std::string("\n[settle]\nrest_speed = 1e-4\nrest_window = 0\n");
  const CaseConfig c = load_case(write_case(t, "window_zero"));
  EXPECT_DOUBLE_EQ(c.settle_rest_window, 0.0);
  EXPECT_DOUBLE_EQ(c.settle_rest_speed, 1e-4);
  const std::string e = error_of(kValid + std::string("\n[settle]\nrest_window = -0.1\n"), "window_negative");
  EXPECT_NE(e.find("settle.rest_window"), std::string::npos) << e;
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
  // [run] likewise.
  EXPECT_DOUBLE_EQ(c.run_rest_window, 0.05);
  const std::string r = kValid + std::string("\n[run]\nrest_window = 0.2\n");
  EXPECT_DOUBLE_EQ(load_case(write_case(r, "run_window")).run_rest_window, 0.2);
  const std::string e2 = error_of(kValid + std::string("\n[run]\nrest_window = -1\n"), "run_window_negative");
  EXPECT_NE(e2.find("run.rest_window"), std::string::npos) << e2;
}

TEST(CaseFile, SyntaxErrorNamesTheLine) {
  const std::string e = error_of(replace(kValid, "mu = 0.46", "mu = = 0.46"), "syntax");
  EXPECT_NE(e.find("tangle_case_test_syntax.toml:15:"), std::string::npos) << e;
  EXPECT_NE(e.find("TOML syntax error"), std::string::npos) << e;
}

TEST(CaseFile, MissingFile) {
  try {
    load_case("/nonexistent/case.toml");
    FAIL();
  } catch (const CaseError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/case.toml: no such file"), std::string::npos);
  }
}

TEST(CaseFile, OverridesApplyBeforeValidation) {
  const std::string p = write_case(kValid, "override");
  const CaseConfig c = load_case(p, {"simulation.memory=false", "fill.count=20", "gate.motion=\"lift\"",
                                     "simulation.contact_model=\"point\""});
  EXPECT_FALSE(c.sim.memory);
  EXPECT_EQ(c.sim.contact_model, ContactModel::Point);
  EXPECT_EQ(c.fill_count, 20u);
  EXPECT_EQ(c.gate, GateMotion::Lift);
  EXPECT_THROW(load_case(p, {"simulation.bogus=1"}), CaseError);
  EXPECT_THROW(load_case(p, {"fill.count=twenty"}), CaseError);
}

TEST(CaseFile, PourTargetHeightAndCheckpointKeys) {
  std::string t = replace(kValid, "count = 10\n", "height = 0.08\n");
  t += "\n[pour]\nbatch = 25\ninterval = 0.01\n\n[checkpoint]\nevery_steps = 1000\nkeep = 5\n";
  t += "\n[output]\nsnapshot_interval = 0.1\n";
  const CaseConfig c = load_case(write_case(t, "pour"));
  EXPECT_TRUE(c.pour);
  EXPECT_DOUBLE_EQ(c.fill_height, 0.08);
  EXPECT_EQ(c.pour_batch, 25u);
  EXPECT_DOUBLE_EQ(c.pour_interval, 0.01);
  EXPECT_EQ(c.checkpoint_steps, 1000u);
  EXPECT_EQ(c.checkpoint_keep, 5u);
  EXPECT_DOUBLE_EQ(c.snapshot_interval, 0.1);
  // A target height without pouring cannot be reached.
  const std::string e = error_of(replace(kValid, "count = 10\n", "height = 0.08\n"), "nopour");
  EXPECT_NE(e.find("fill.height"), std::string::npos) << e;
  EXPECT_NE(e.find("[pour]"), std::string::npos) << e;
}

TEST(CaseFile, EffectiveTextReloadsToTheSameCase) {
  const std::string p = write_case(kValid, "text");
  const CaseConfig a = load_case(p, {"fill.count=33", "simulation.memory=false"});
  const CaseConfig b = load_case_text(a.text, "copy", a.name);
  EXPECT_EQ(b.fill_count, 33u);
  EXPECT_FALSE(b.sim.memory);
  EXPECT_EQ(b.text, a.text);
  EXPECT_DOUBLE_EQ(b.particle_particle.kn, a.particle_particle.kn);
}

TEST(CaseFile, CustomCompositeOfPieces) {
  // An L of two boxes, a sphere on its corner and a tetrahedron: any glued convex pieces.
  std::string t = replace(kValid, R"([[particles]]
name = "bead")", R"([[particles]]
name = "ell"
shape = "composite"
density = 1000.0
[[particles.pieces]]
shape = "box"
size = [0.02, 0.004, 0.004]
[[particles.pieces]]
shape = "box"
size = [0.004, 0.02, 0.004]
position = [-0.008, 0.008, 0.0]
[[particles.pieces]]
shape = "polyhedron"
vertices = [[0, 0, 0.002], [0.004, 0, 0.002], [0, 0.004, 0.002], [0, 0, 0.006]]
crust = 1e-6

[[particles]]
name = "bead")");
  const CaseConfig c = load_case(write_case(t, "composite"));
  ASSERT_EQ(c.types.size(), 2u);
  ASSERT_EQ(c.types[0].pieces.size(), 3u);
  const ParticleType ell = make_type(c.types[0]);
  EXPECT_EQ(ell.pieces.size(), 3u);
  // Two 20 x 4 x 4 mm boxes overlapping in a 4 mm cube, plus the tetrahedron's
  // 0.004^3/6 m^3 (it sits on top of the first box, so they do not overlap; its
  // vertices are the core's, and a 1 um crust adds 4e-11 m^3).
  const double v = 2 * 0.02 * 0.004 * 0.004 - 0.004 * 0.004 * 0.004 + 0.004 * 0.004 * 0.004 / 6.0;
  EXPECT_NEAR(ell.volume, v, 2e-3 * v);
  std::string e = error_of(replace(t, "crust = 1e-6", "crust = 1e-6\nradius = 1"), "piecekey");
  EXPECT_NE(e.find("unknown key 'particles[0].pieces[2].radius'"), std::string::npos) << e;
  e = error_of(replace(t, "shape = \"polyhedron\"", "shape = \"torus\""), "pieceshape");
  EXPECT_NE(e.find("particles[0].pieces[2].shape"), std::string::npos) << e;
}

TEST(CaseFile, EveryShippedCaseLoads) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(source_dir() / "data" / "cases")) {
    if (e.path().extension() != ".toml") continue;
    EXPECT_NO_THROW(load_case(e.path().string())) << e.path();
    ++n;
  }
  EXPECT_GE(n, 2);
}

}  // namespace
}  // namespace tangle

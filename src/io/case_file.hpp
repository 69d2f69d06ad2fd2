// Case files (TOML, SI units). Every key is validated (DESIGN.md decision 7): an
// unknown key, a missing required key or a bad value stops with the file, the
// line and what was expected. The keys and their defaults are listed in README.md.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "model/material.hpp"
#include "solver/system.hpp"

namespace tangle {

struct CaseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct TypeSpec {
  std::string name;
  std::string shape;  // "sphere", "cross", "box", "cylinder", "coin"
  double radius = 0.0;        // sphere, cylinder [m]
  double density = 0.0;       // [kg/m^3]
  double arm_length = 0.027;  // cross (Fig. 4b) [m]
  double arm_width = 0.002;
  double thickness = 0.003;   // cross, coin [m]
  double diameter = 0.027;    // coin: circumscribed diameter of the cross [m]
  Vec3 size = Vec3::Zero();   // box: full edge lengths [m]
  double height = 0.0;        // cylinder [m]
  double crust = -1.0;        // < 0: default_crust (5 % of the smallest dimension)
  // shape = "composite": convex pieces posed in the particle's frame (any frame:
  // make_composite_type moves them to the principal frame).
  struct PieceSpec {
    std::string shape;          // "sphere", "box", "cylinder", "polyhedron"
    Vec3 position = Vec3::Zero();
    Vec3 rotation = Vec3::Zero();   // rotation vector (axis x angle) [rad]
    double radius = 0.0, height = 0.0;
    Vec3 size = Vec3::Zero();
    std::vector<Vec3> vertices;     // polyhedron: the vertices of its convex hull [m]
    double crust = -1.0;
  };
  std::vector<PieceSpec> pieces;
};

// The particle type a spec describes (mass properties in the principal frame).
ParticleType make_type(const TypeSpec& t);

enum class GateMotion { None, Instant, Lift };

struct CaseConfig {
  std::string path;
  std::string name;
  SimParams sim;
  int threads = 0;                  // 0: OpenMP default
  std::uint64_t seed = 1;
  std::vector<TypeSpec> types;
  MaterialSpec particle_particle, particle_wall;

  double box_length = 0.64, box_width = 0.20, box_height = 0.30;  // Fig. 4a [m]

  GateMotion gate = GateMotion::None;
  double gate_x = 0.0;              // L0 [m]
  double gate_acceleration = 43.0;  // [m/s^2], Section III A
  double gate_max_speed = 3.0;      // [m/s]
  bool gate_friction = true;

  std::string fill_type;
  std::size_t fill_count = 0;
  double fill_length = 0.0;         // L0 of the column; default gate_x
  double fill_width = 0.0;          // W0; default box width
  double fill_gap = 0.1;            // lattice gap as a fraction of the diameter
  double fill_speed = 0.05;         // random initial speed [m/s]
  double fill_height = 0.0;         // pour: target settled height H0 [m]; 0: pour `count`

  // Pouring (the [pour] table): batches of particles at random positions and
  // orientations, without overlap, in a band above the pile.
  bool pour = false;
  std::size_t pour_batch = 50;      // particles per batch
  double pour_interval = 0.02;      // simulated seconds between batches
  double pour_drop = 0.01;          // gap between the pile top and the band [m]
  double pour_band = 0.03;          // thickness of the insertion band [m]
  double pour_speed = 0.0;          // initial downward speed [m/s]
  double pour_slow_speed = 0.05;    // a particle slower than this counts as settled [m/s]

  double settle_rest_speed = 1e-3;  // [m/s]
  double settle_t_max = 2.0;        // [s]
  double settle_rest_window = 0.05; // [s] the mean speed stays below rest_speed this long
  double run_rest_speed = 1e-3;     // [m/s]
  double run_t_min = 0.05;          // [s] the rest criterion is not checked before
  double run_t_max = 2.0;           // [s]
  double run_rest_window = 0.05;    // [s] at rest this long
  double check_interval = 1e-3;     // [s] of simulated time between stop checks / samples

  std::string output_dir;           // default: runs/<case name>
  double snapshot_interval = 0.05;  // simulated seconds between snapshots; 0: only before_gate and final
  std::uint64_t checkpoint_steps = 0;     // a checkpoint every this many steps; 0: off
  double checkpoint_seconds = 600.0;      // and every this many wall-clock seconds; 0: off
  std::size_t checkpoint_keep = 3;        // the last K checkpoints are kept

  std::string text;                 // the effective case (overrides applied), as TOML
};

// Reads and validates a case file; throws CaseError("file:line: message").
// `overrides` are "table.key=value" strings (TOML values) applied before validation,
// as `tangle run --set` gives them.
CaseConfig load_case(const std::string& path, const std::vector<std::string>& overrides = {});

// The same from TOML text (a checkpoint's copy of its case); `source` names it in errors
// and `name` is the case name.
CaseConfig load_case_text(const std::string& text, const std::string& source,
                          const std::string& name, const std::vector<std::string>& overrides = {});

// Parses a material table's keys from a TOML string (tests use it); `where` names it.
MaterialSpec parse_material_string(const std::string& toml_text, const std::string& where);

}  // namespace tangle

// The simulated system and its time step: the data flow of DESIGN.md,
//   store -> broad phase -> narrow phase -> contact forces -> accumulation -> integrator.
// Every stage is OpenMP-parallel and deterministic: the same bits for any thread
// count, for any storage order, and across checkpoint/restart, because each
// contact's force depends only on its two bodies (oriented by id) and each
// particle sums its contacts in an order fixed by ids (DESIGN.md decision 3, 10).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "broadphase/cell_grid.hpp"
#include "contacts/contact_set.hpp"
#include "contacts/narrow_phase.hpp"
#include "model/material.hpp"
#include "model/particle_store.hpp"
#include "model/particle_type.hpp"
#include "model/wall.hpp"

namespace tangle {

// The contact of polytope pieces (boxes) that touch face to face: the overlap patch of
// contact_patch.hpp (a Winkler bed over the faces' overlap, with its line bed and point
// rule; the default), or the paper's point contact alone (DESIGN.md decision 4: GJK's
// closest points, one force per piece pair, the point a closest feature's centroid on a
// plane wall).
enum class ContactModel : std::uint8_t { Patch = 0, Point = 1 };

struct SimParams {
  double dt = 1e-6;                         // [s]
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);     // [m/s^2]
  bool memory = true;                       // tangential (and rolling) history terms
  ContactModel contact_model = ContactModel::Patch;
  double skin = -1.0;                       // Verlet skin [m]; < 0: 0.1 x smallest bounding diameter
  bool allow_large_dt = false;              // accept dt > T_c / 10
};

// Wall-clock seconds spent in each stage of the step, accumulated since the start.
struct StageTimes {
  double integrate = 0;  // first half step (kick, drift), walls, displacement check
  double rebuild = 0;    // re-sort, cell grid, neighbour lists, history carry
  double forces = 0;     // narrow phase, contact law, accumulation, second half kick
};

struct Diagnostics {
  double mean_speed = 0, max_speed = 0, mean_omega = 0;
  double ke_trans = 0, ke_rot = 0;
  std::size_t contacts = 0, wall_contacts = 0;
  Vec3 com = Vec3::Zero();
};

// Why a set-up was refused, with what was expected.
struct SetupError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class System {
 public:
  SimParams params;
  std::vector<ParticleType> types;
  std::vector<Wall> walls;
  MaterialSpec particle_particle;
  MaterialSpec particle_wall;
  ParticleStore store;
  ContactSet contacts;

  double time = 0.0;
  std::uint64_t step_count = 0;
  std::uint64_t rebuild_count = 0;
  NarrowStats narrow_stats;  // how each narrow-phase level resolved, since the start
  StageTimes stage_times;
  static constexpr std::size_t kMaxPieces = 8;

  // Resolves the coefficients of every material pair, checks the time step against
  // T_c / 10, builds the neighbour lists and evaluates the initial forces. Call after
  // changing types, walls, materials or adding particles. `carry` restores contact
  // history (from a checkpoint). With forces_valid the store's f and t are kept
  // (a restart): evaluating the law again would advance the tangential history a
  // second time and use full-step instead of half-step velocities.
  void prepare(std::span<const KeyedHistory> carry = {}, bool forces_valid = false);

  // One velocity-Verlet step of dt.
  void step();

  // Forces on the current state (no integration). Public for tests.
  void compute_forces();

  Diagnostics diagnostics() const;
  double skin() const { return skin_; }
  // Smallest contact time T_c over all material pairs, and the pair it belongs to.
  double min_contact_time(std::string* which = nullptr) const;

  // Every touching contact, keyed by ids (for checkpoints).
  std::vector<KeyedHistory> history() const;

 private:
  void resolve_coefficients();
  void rebuild();
  bool spheres_only() const;
  RowLayout row_layout() const;
  // compute_forces, and with kick the second half kick of the step in the same pass
  // as the gather (each particle's own f and t, so the same bits as a separate loop).
  void forces(bool kick);
  template <bool Memory, bool Rolling>
  void compute_forces_impl(bool kick);
  template <bool Memory, bool Rolling>
  void generic_contacts(NarrowStats& st);
  // Every particle a single sphere: the pair loop, wall loop and gather of
  // solver/sphere_forces.cpp (its own translation unit, so that GCC inlines the law and
  // the Eigen helpers into it: in system.cpp its inlining limits are reached).
  template <bool Memory, bool Rolling>
  void sphere_forces(bool kick);
  // The first half step (kick, drift) of a system of single spheres; returns the
  // largest squared displacement since the last rebuild.
  double sphere_kick_drift();
  struct KickCoeffs {
    double inv_m;   // 1 / m [1/kg]
    double kick_w;  // 0.5 dt / I of an isotropic type [1/(kg m^2) s]
    Vec3 weight;    // m g [N]
    bool isotropic;
  };
  const KickCoeffs* kick_coeffs();
  std::vector<KickCoeffs> kick_;
  std::vector<double> kick_v_;  // 0.5 dt / m per type (sphere_kick_drift)
  std::vector<ConvexPiece> plates_;       // walls as GJK shapes (rectangles)
  std::vector<std::uint32_t> piece_offset_;  // first piece pose of each particle (storage order)
  std::vector<Pose> piece_pose_;             // world pose of every piece, this step

  std::vector<ContactCoeffs> pp_coeffs_;  // [type_a * ntypes + type_b]
  std::vector<ContactCoeffs> pw_coeffs_;  // [type * nwalls + wall]
  std::vector<double> pp_reff_;           // reduced radius R_ij of (A5) per piece-type pair
  std::vector<double> radius_;            // bounding radius per storage index
  std::vector<std::uint32_t> perm_;
  // The force loop's split of its items over the threads by their cost (cost_split,
  // solver/cost_split.hpp; the generic loop's groups, the sphere loop's rows): the prefix
  // sums of the items' cost, and each thread's share's sum.
  std::vector<std::uint64_t> split_cost_, cost_part_;
  std::vector<std::size_t> split_starts_;  // each thread's first item, and the count
  std::uint64_t split_rebuild_ = ~0ull, split_step_ = 0;
  std::size_t split_threads_ = 0;  // the team the kept split was made for
  bool split_fresh_ = true;
  void prepare_split(std::size_t n_items);
  template <class Cost>
  std::pair<std::size_t, std::size_t> cost_split(std::size_t n_items, Cost&& cost);
  std::pair<std::size_t, std::size_t> group_split();
  std::vector<IndexPair> candidates_;  // the lean layout's, during a rebuild (the others stream them)
  ContactSet::Carry carry_;            // only during a rebuild
  CellGrid grid_;
  double skin_ = 0.0;
  double max_bounding_ = 0.0;
  double wall_disp_ = 0.0;
  bool rolling_ = false;
};

}  // namespace tangle

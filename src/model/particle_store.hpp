// Particle storage in structure-of-arrays form (DESIGN.md decision 2).
//
// Every per-particle field is declared once in TANGLE_PARTICLE_FIELDS; resizing,
// re-sorting (permute) and checkpointing follow that one list, so a new field can
// not be forgotten by one of them. The storage index of a particle changes when
// the store is re-sorted by cell for locality; its `id` never does, and every
// persistent state (contact history, output) is keyed by id.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "kernels/vec.hpp"

namespace tangle {

// X(type, name, checkpointed)
#define TANGLE_PARTICLE_FIELDS(X) \
  X(std::uint32_t, id, true)      \
  X(std::uint16_t, type, true)    \
  X(Vec3, x, true)                \
  X(Vec3, v, true)                \
  X(Quat, q, true)                \
  X(Vec3, w, true)                \
  X(Vec3, f, true)                \
  X(Vec3, t, true)                \
  X(Vec3, x_ref, false)           \
  X(Quat, q_ref, false)

class ParticleStore {
 public:
#define TANGLE_DECLARE_FIELD(T, name, ckpt) std::vector<T> name;
  TANGLE_PARTICLE_FIELDS(TANGLE_DECLARE_FIELD)
#undef TANGLE_DECLARE_FIELD

  std::size_t size() const { return id.size(); }

  void resize(std::size_t n);
  void reserve(std::size_t n);

  // Appends a particle at rest; returns its storage index. Ids are assigned in
  // creation order, 0, 1, 2, ...
  std::size_t add(std::uint16_t type_index, const Vec3& position, const Quat& orientation);

  // Reorders every field so that new index k holds old index perm[k].
  void permute(std::span<const std::uint32_t> perm);

  // Storage index of each id (index_of_id[id] = k), rebuilt by permute() and add().
  std::vector<std::uint32_t> index_of_id;
  std::uint32_t next_id = 0;
};

}  // namespace tangle

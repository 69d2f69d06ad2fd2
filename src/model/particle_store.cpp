#include "model/particle_store.hpp"

#include "solver/parallel.hpp"


namespace tangle {

void ParticleStore::resize(std::size_t n) {
#define TANGLE_RESIZE(T, name, ckpt) name.resize(n);
  TANGLE_PARTICLE_FIELDS(TANGLE_RESIZE)
#undef TANGLE_RESIZE
}

void ParticleStore::reserve(std::size_t n) {
#define TANGLE_RESERVE(T, name, ckpt) name.reserve(n);
  TANGLE_PARTICLE_FIELDS(TANGLE_RESERVE)
#undef TANGLE_RESERVE
}

std::size_t ParticleStore::add(std::uint16_t type_index, const Vec3& position,
                               const Quat& orientation) {
  const std::size_t k = size();
  resize(k + 1);
  id[k] = next_id++;
  type[k] = type_index;
  x[k] = position;
  v[k] = Vec3::Zero();
  q[k] = orientation.normalized();
  w[k] = Vec3::Zero();
  f[k] = Vec3::Zero();
  t[k] = Vec3::Zero();
  x_ref[k] = position;
  q_ref[k] = q[k];
  if (index_of_id.size() <= id[k]) index_of_id.resize(id[k] + 1);
  index_of_id[id[k]] = static_cast<std::uint32_t>(k);
  return k;
}

namespace {
// Gathers into a fresh array and swaps it in: one allocation per field per rebuild,
// never per step.
template <class T>
void permute_field(std::vector<T>& field, std::span<const std::uint32_t> perm) {
  const std::size_t n = field.size();
  std::vector<T> tmp(n);
#pragma omp parallel for schedule(static) if (n >= kMinParallel)
  for (std::size_t k = 0; k < n; ++k) tmp[k] = field[perm[k]];
  field.swap(tmp);
}
}  // namespace

void ParticleStore::permute(std::span<const std::uint32_t> perm) {
#define TANGLE_PERMUTE(T, name, ckpt) permute_field(name, perm);
  TANGLE_PARTICLE_FIELDS(TANGLE_PERMUTE)
#undef TANGLE_PERMUTE
  for (std::size_t k = 0; k < size(); ++k) index_of_id[id[k]] = static_cast<std::uint32_t>(k);
}

}  // namespace tangle

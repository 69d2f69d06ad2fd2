// A system's only wall: the infinite floor z = 0, normal +z (the cross tests' scene).
#pragma once
#include "solver/system.hpp"

namespace tangle::test {

inline void floor_only(System& sys) {
  Wall f;
  f.name = "floor";
  f.point = Vec3::Zero();
  f.normal = Vec3::UnitZ();
  sys.walls.push_back(f);
}

}  // namespace tangle::test

// Residual velocity of a settled packing, Appendix B 1 and Fig. 22 of the paper:
// with the history terms the mean speed falls to round-off (the paper: below
// 1e-10 m/s), without them it stays above 1e-4 m/s. The paper uses 750 spheres;
// CI uses 100 (scripts/validate/settling runs the 750).
#include <gtest/gtest.h>

#include "solver/scenes.hpp"

namespace tangle {
namespace {

Diagnostics settle(bool memory, double t_end) {
  System sys;
  PackingSpec p;
  p.count = 100;
  p.radius = 1e-3;
  build_sphere_packing(sys, p, false);
  sys.params.memory = memory;
  sys.particle_particle.mu_r = 0.1;
  sys.particle_wall.mu_r = 0.1;
  sys.prepare();
  while (sys.time < t_end) sys.step();
  return sys.diagnostics();
}

TEST(Settling, MemoryReachesTrueRest) {
  const Diagnostics d = settle(true, 0.8);
  EXPECT_LT(d.mean_speed, 1e-10);
  EXPECT_LT(d.mean_omega, 1e-8);
  EXPECT_GT(d.contacts, 100u);
}

TEST(Settling, WithoutMemoryKeepsCreeping) {
  const Diagnostics d = settle(false, 0.8);
  EXPECT_GT(d.mean_speed, 1e-4);
  EXPECT_GT(d.mean_omega, 1e-2);
}

}  // namespace
}  // namespace tangle

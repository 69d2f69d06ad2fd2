// Case-file text shared by the tests that run whole cases: the contact parameters of
// Table I (k_n = 4.5e5 N/m, e_n = 0.85, k_t = 300 N/m, gamma_t = 1e3 1/s; mu 0.46
// between crosses, 0.62 against the walls), as the TOML tables of a case file.
#pragma once
#include <sstream>
#include <string>

namespace tangle::test {

inline constexpr const char* kTable1Materials = R"(
[materials.particle_particle]
kn = 4.5e5
en = 0.85
kt = 300.0
gamma_t = 1000.0
mu = 0.46

[materials.particle_wall]
kn = 4.5e5
en = 0.85
kt = 300.0
gamma_t = 1000.0
mu = 0.62
)";

// The poured column of CrossSettling/PouredColumn (cross_settling_test.cpp): 30 of the
// paper's crosses poured into a 5 x 5 cm box, Table I, settled to 1e-9 m/s or t_max.
inline std::string poured_column_case(int seed, double t_max) {
  std::ostringstream o;
  o << "[simulation]\ndt = 2.5e-6\nseed = " << seed << R"(

[[particles]]
name = "cross"
shape = "cross"
density = 770.0
)" << kTable1Materials << R"(
[box]
length = 0.05
width = 0.05
height = 0.20

[fill]
type = "cross"
count = 30

[pour]
batch = 20
interval = 0.03
band = 0.04

[settle]
rest_speed = 1e-9
t_max = )" << t_max << "\n";
  return o.str();
}

}  // namespace tangle::test

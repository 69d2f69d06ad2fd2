// Case-file text shared by the tests that run whole cases: the contact parameters of
// Table I (k_n = 4.5e5 N/m, e_n = 0.85, k_t = 300 N/m, gamma_t = 1e3 1/s; mu 0.46
// between crosses, 0.62 against the walls), as the TOML tables of a case file.
#pragma once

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

}  // namespace tangle::test

// Floating-point exceptions on in tests (STYLE.md, "Errors"): an invalid
// operation, a division by zero or an overflow traps (SIGFPE) at the line that
// caused it instead of spreading a NaN through a whole simulation.
//
// Include once per test executable; the static object arms the traps before
// main() runs, hence before the OpenMP worker threads exist, which inherit the
// floating-point environment of the thread that creates them.
#pragma once
#include <cfenv>

namespace tangle::test {

struct FpExceptionsOn {
  FpExceptionsOn() { feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW); }
};
inline const FpExceptionsOn fp_exceptions_on{};

}  // namespace tangle::test

// Below this many items a loop runs on one thread: the fork/join of an OpenMP
// region (microseconds, far more when the cores are shared) would cost more than
// the work. Results do not depend on it (every reduction has a fixed order).
#pragma once
#include <cstddef>

namespace tangle {
inline constexpr std::size_t kMinParallel = 2048;
}

cmake_minimum_required(VERSION 3.22)
project(tangle VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: this is a simulation code, a Debug build is 20x slower.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TANGLE_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
option(TANGLE_SANITIZE_ADDRESS "Build with AddressSanitizer + UBSan" OFF)
option(TANGLE_SANITIZE_THREAD "Build with ThreadSanitizer" OFF)
option(TANGLE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TANGLE_BUILD_BENCH "Build the Google Benchmark executables" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(ccd REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)

add_library(tangle_options INTERFACE)
target_compile_options(tangle_options INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter)
if(TANGLE_NATIVE)
  target_compile_options(tangle_options INTERFACE -march=native)
endif()
# -ffp-contract=off: FMA contraction would make results depend on the compiler's
# choices per loop; bitwise determinism across thread counts does not need it, but
# reproducible results between builds of the same source do.
target_compile_options(tangle_options INTERFACE -ffp-contract=off)
if(TANGLE_SANITIZE_ADDRESS)
  target_compile_options(tangle_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(tangle_options INTERFACE -fsanitize=address,undefined)
endif()
if(TANGLE_SANITIZE_THREAD)
  target_compile_options(tangle_options INTERFACE -fsanitize=thread)
  target_link_options(tangle_options INTERFACE -fsanitize=thread)
endif()

# kernels/: header-only, no allocation, no I/O, no OpenMP.
add_library(tangle_kernels INTERFACE)
target_include_directories(tangle_kernels INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tangle_kernels INTERFACE Eigen3::Eigen tangle_options)

add_subdirectory(src)

if(TANGLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TANGLE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

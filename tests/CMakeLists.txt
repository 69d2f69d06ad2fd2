find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per test file keeps rebuilds small; each registers its cases with ctest.
function(tangle_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tangle_core GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "TANGLE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# --- kernels ---
# --- model ---
# --- broadphase ---
# --- contacts ---
# --- solver ---
# --- io / app ---

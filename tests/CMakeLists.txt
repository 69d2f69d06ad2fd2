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
tangle_test(contact_params_test kernels/contact_params_test.cpp)
tangle_test(contact_law_test kernels/contact_law_test.cpp)
tangle_test(rigid_body_test kernels/rigid_body_test.cpp)
# --- model ---
# --- broadphase ---
tangle_test(cell_grid_test broadphase/cell_grid_test.cpp)
# --- contacts ---
# --- solver ---
tangle_test(impact_test solver/impact_test.cpp)
tangle_test(rolling_test solver/rolling_test.cpp)
tangle_test(slope_test solver/slope_test.cpp)
tangle_test(determinism_test solver/determinism_test.cpp)
tangle_test(settling_test solver/settling_test.cpp)
# --- io / app ---

find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per test file keeps rebuilds small; each registers its cases with ctest.
function(tangle_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tangle_core GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE TANGLE_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "TANGLE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# --- kernels ---
tangle_test(contact_params_test kernels/contact_params_test.cpp)
tangle_test(contact_law_test kernels/contact_law_test.cpp)
tangle_test(rigid_body_test kernels/rigid_body_test.cpp)
# Narrow phase (GJK, box SAT, libccd fallback): header-only, so no tangle_core.
add_executable(gjk_test kernels/gjk_test.cpp)
target_link_libraries(gjk_test PRIVATE tangle_kernels ccd GTest::gtest GTest::gtest_main)
gtest_discover_tests(gjk_test DISCOVERY_TIMEOUT 60)
# --- model ---
tangle_test(particle_type_test model/particle_type_test.cpp)
# --- broadphase ---
tangle_test(cell_grid_test broadphase/cell_grid_test.cpp)
# --- contacts ---
tangle_test(cross_contact_test contacts/cross_contact_test.cpp)
tangle_test(contact_patch_test contacts/contact_patch_test.cpp)
tangle_test(cross_settling_test contacts/cross_settling_test.cpp)
tangle_test(patch_friction_test contacts/patch_friction_test.cpp)
tangle_test(point_model_test contacts/point_model_test.cpp)
tangle_test(cylinder_patch_test contacts/cylinder_patch_test.cpp)
tangle_test(persistent_bed_test contacts/persistent_bed_test.cpp)
# --- solver ---
tangle_test(impact_test solver/impact_test.cpp)
tangle_test(rolling_test solver/rolling_test.cpp)
tangle_test(slope_test solver/slope_test.cpp)
tangle_test(determinism_test solver/determinism_test.cpp)
tangle_test(fast_paths_test solver/fast_paths_test.cpp)
tangle_test(settling_test solver/settling_test.cpp)
tangle_test(contact_network_test solver/contact_network_test.cpp)
# --- io / app ---
tangle_test(case_file_test io/case_file_test.cpp)
tangle_test(snapshot_test io/snapshot_test.cpp)
tangle_test(checkpoint_test io/checkpoint_test.cpp)
tangle_test(h5_test io/h5_test.cpp)

# The command line itself: `tangle params` reproduces Table II of the paper.
add_test(NAME app.params_table2
  COMMAND tangle params --density 2500 --radius 1e-3 --en 0.45 --et 0.3 --delta-max 5e-6 --vmax 2.6205 --json)
set_tests_properties(app.params_table2 PROPERTIES
  PASS_REGULAR_EXPRESSION "\"kn\": 73[0-9][0-9][0-9][0-9]\\.[0-9]*, .*\"kt\": 22[0-9][0-9][0-9][0-9]\\.")
add_test(NAME app.params_help COMMAND tangle params --help)
set_tests_properties(app.params_help PROPERTIES PASS_REGULAR_EXPRESSION "--delta-max.*--vmax.*--mu-r")
add_test(NAME app.run_bad_case COMMAND tangle run ${PROJECT_SOURCE_DIR}/tests/data/bad_unknown_key.toml)
set_tests_properties(app.run_bad_case PROPERTIES WILL_FAIL FALSE
  PASS_REGULAR_EXPRESSION "bad_unknown_key.toml:4: unknown key 'simulation.time_step'")
# A complete tiny dam-break through the command line, to rest.
add_test(NAME app.run_tiny_dambreak
  COMMAND tangle run ${PROJECT_SOURCE_DIR}/data/cases/spheres_demo.toml --quiet
          --set fill.count=200 --set run.t_max=0.3 -o ${CMAKE_CURRENT_BINARY_DIR}/runs/tiny)
set_tests_properties(app.run_tiny_dambreak PROPERTIES PASS_REGULAR_EXPRESSION "regime (collapsed|fractured)"
  FIXTURES_SETUP tiny_run)
# What the tiny run left: a checkpoint `info` describes, a finished run `resume` reports
# again, snapshots `analyze` measures.
set(tiny ${CMAKE_CURRENT_BINARY_DIR}/runs/tiny)
add_test(NAME app.info_checkpoint COMMAND tangle info ${tiny}/checkpoints/ckpt_000001.h5)
set_tests_properties(app.info_checkpoint PROPERTIES FIXTURES_REQUIRED tiny_run
  PASS_REGULAR_EXPRESSION "tangle-checkpoint version 4.*phase +done")
add_test(NAME app.info_not_hdf5 COMMAND tangle info ${PROJECT_SOURCE_DIR}/README.md)
set_tests_properties(app.info_not_hdf5 PROPERTIES PASS_REGULAR_EXPRESSION "README.md: not an HDF5 file")
add_test(NAME app.resume_finished COMMAND tangle resume ${tiny} --quiet)
set_tests_properties(app.resume_finished PROPERTIES FIXTURES_REQUIRED tiny_run RESOURCE_LOCK tiny_run
  PASS_REGULAR_EXPRESSION "regime (collapsed|fractured)")
add_test(NAME app.analyze_tiny COMMAND tangle analyze ${tiny})
set_tests_properties(app.analyze_tiny PROPERTIES FIXTURES_REQUIRED tiny_run RESOURCE_LOCK tiny_run
  PASS_REGULAR_EXPRESSION "coordination [0-9.]+ per contact point")
# --- analysis (issue 6) ---
function(tangle_analysis_test name)
  tangle_test(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tangle_analysis)
endfunction()
tangle_analysis_test(analysis_deposit_test analysis/deposit_test.cpp)
tangle_analysis_test(analysis_network_test analysis/network_test.cpp)
tangle_analysis_test(analysis_timeseries_test analysis/timeseries_test.cpp)
tangle_analysis_test(analysis_snapshot_test analysis/snapshot_reader_test.cpp)
tangle_analysis_test(analysis_sweep_test analysis/sweep_test.cpp)
# The analyze and sweep subcommands on their own (main.cpp registers the same ones).
add_executable(tangle_analyze_cli analysis/analyze_cli_main.cpp ${PROJECT_SOURCE_DIR}/src/app/analyze_cmd.cpp)
target_link_libraries(tangle_analyze_cli PRIVATE tangle_analysis)
# analyze, sweep --table and every figure script on synthetic runs written to the spec.
add_test(NAME analysis.figures
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/analysis/figures_test.py
          $<TARGET_FILE:tangle_analyze_cli> ${CMAKE_CURRENT_BINARY_DIR}/analysis_figures)
set_tests_properties(analysis.figures PROPERTIES TIMEOUT 300 PASS_REGULAR_EXPRESSION "figures test: OK")
# --- end analysis (issue 6) ---
# Pouring; exact restart and kill-resume (issue 4): restart_test spawns the tangle binary.
tangle_test(pour_test solver/pour_test.cpp)
tangle_test(restart_test solver/restart_test.cpp)
target_compile_definitions(restart_test PRIVATE TANGLE_BINARY="$<TARGET_FILE:tangle>")
add_dependencies(restart_test tangle)
# Dense packings, compartments and `tangle pack` (issue 5).
tangle_test(pack_test solver/pack_test.cpp)

find_package(benchmark REQUIRED)

function(tangle_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tangle_core benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endfunction()

# --- kernels ---
# narrow phase: GJK cold/warm, box SAT, cached axis, libccd MPR/GJK, deep fallback [ns/pair]
add_executable(narrowphase_bench narrowphase_bench.cpp)
target_link_libraries(narrowphase_bench PRIVATE tangle_kernels ccd benchmark::benchmark)
# sphere contact law (BM_ContactForce): in sphere_bench, registered under steps
# --- steps ---
# sphere engine: contact law, cell list, history carry, forces, whole step
tangle_bench(sphere_bench sphere_bench.cpp)
# crosses: whole step with the narrow-phase levels counted
tangle_bench(cross_bench cross_bench.cpp)

# --- scale (issue 5) ---
# the dense packings of every step benchmark (settled spheres, packed crosses, compartments)
add_library(tangle_bench_packings STATIC bench_packings.cpp)
target_link_libraries(tangle_bench_packings PUBLIC tangle_core)
target_link_libraries(sphere_bench PRIVATE tangle_bench_packings)
target_link_libraries(cross_bench PRIVATE tangle_bench_packings)
# whole step over 1..nproc threads at 10^5 / 10^6, by stage, with memory per particle
add_executable(scaling_bench scaling_bench.cpp)
target_link_libraries(scaling_bench PRIVATE tangle_bench_packings)
if(TANGLE_BUILD_TESTS)
  # The small version runs in ctest so that it cannot rot: 10^4 particles, a few steps.
  add_test(NAME bench.scaling_quick
    COMMAND scaling_bench --quick --threads 1,2 --csv ${CMAKE_CURRENT_BINARY_DIR}/scaling_quick.csv)
  set_tests_properties(bench.scaling_quick PROPERTIES
    FIXTURES_SETUP scaling_csv
    PASS_REGULAR_EXPRESSION "cross +10000 +2 .*sum of the arrays above")
  add_test(NAME bench.plot_scaling
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/plot_scaling.py
            ${CMAKE_CURRENT_BINARY_DIR}/scaling_quick.csv -o ${CMAKE_CURRENT_BINARY_DIR}/scaling_quick.png)
  set_tests_properties(bench.plot_scaling PROPERTIES FIXTURES_REQUIRED scaling_csv)
endif()

# checkpoint write and read-back at 10^6 (issue 5: under 5 s each), with the phases
add_executable(checkpoint_bench checkpoint_bench.cpp)
target_link_libraries(checkpoint_bench PRIVATE tangle_bench_packings)
if(TANGLE_BUILD_TESTS)
  # 10^4 barely relaxed crosses and spheres; fails (exit status 1) when the read-back differs
  add_test(NAME bench.checkpoint_quick
    COMMAND checkpoint_bench --quick --dir ${CMAKE_CURRENT_BINARY_DIR}/checkpoint_quick)
  set_tests_properties(bench.checkpoint_quick PROPERTIES FAIL_REGULAR_EXPRESSION "DIFFERS")
endif()

# --- LIGGGHTS comparison (issue 2) ---
# writes BM_Step's settled 10^4-sphere packing as a LIGGGHTS case (scripts/liggghts_compare)
add_executable(liggghts_export liggghts_export.cpp)
target_link_libraries(liggghts_export PRIVATE tangle_bench_packings)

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

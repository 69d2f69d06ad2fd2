find_package(benchmark REQUIRED)

function(tangle_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tangle_core benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endfunction()

# --- kernels ---
# --- steps ---

add_library(tangle_core
  model/particle_type.cpp
  model/particle_store.cpp
  broadphase/cell_grid.cpp
  contacts/contact_set.cpp
  contacts/narrow_phase.cpp
  solver/system.cpp
  solver/sphere_forces.cpp
  io/case_file.cpp
  solver/scenes.cpp
  solver/dam_break.cpp
  solver/pour.cpp
  io/h5.cpp
  io/checkpoint.cpp
  io/snapshot.cpp
  solver/contact_network.cpp
)
target_include_directories(tangle_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR})
target_link_libraries(tangle_core PUBLIC tangle_kernels OpenMP::OpenMP_CXX fmt::fmt
  ccd tomlplusplus::tomlplusplus CLI11::CLI11 ${HDF5_C_LIBRARIES})
target_include_directories(tangle_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})

add_executable(tangle app/main.cpp)
target_link_libraries(tangle PRIVATE tangle_core)
set_target_properties(tangle PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# --- analysis (issue 6) ---
# The paper's analyses: images, deposit, force network, fabric, time series.
add_library(tangle_analysis
  analysis/frame.cpp
  analysis/raster.cpp
  analysis/deposit.cpp
  analysis/network.cpp
  analysis/timeseries.cpp
  analysis/json.cpp
  analysis/snapshot_reader.cpp
  analysis/run_analysis.cpp
  analysis/sweep.cpp
)
target_link_libraries(tangle_analysis PUBLIC tangle_core)
# `tangle analyze` and `tangle sweep` (main.cpp calls add_analyze_command / add_sweep_command).
target_sources(tangle PRIVATE app/analyze_cmd.cpp)
target_link_libraries(tangle PRIVATE tangle_analysis)
# --- end analysis (issue 6) ---

# issue 5: dense packings and `tangle pack`
target_sources(tangle_core PRIVATE solver/pack.cpp app/pack_cmd.cpp)
# The narrow phase and the contact patch are inlined into System::generic_contacts
# (system.cpp); at GCC's default limits the 3-vector helpers of Eigen (products,
# cross products) and parts of the patch were called out of line, ~6 % of a dense
# cross step in perf. Raised for this file only.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(solver/system.cpp PROPERTIES COMPILE_OPTIONS
    "--param=max-inline-insns-single=2000;--param=large-function-growth=2000;--param=inline-unit-growth=400")
endif()

# metro_core does all the work; the metro executable is a thin command-line front.
add_library(metro_core STATIC
  error.cpp
  input_file.cpp
  detect_format.cpp
  read_ply.cpp
  read_off.cpp
  read_obj.cpp
  read_stl.cpp
  read_inventor.cpp
  read_raw.cpp
  temp_dir.cpp
  union_find.cpp
  exact_sum.cpp
  json.cpp
  mesh_stats.cpp
  ingest.cpp
  memory_budget.cpp
  huge_pages.cpp
  version.cpp
  sample_faces.cpp
  face_grid.cpp
  embree_index.cpp
  side_stats.cpp
  nearest_index.cpp
  brick_index.cpp
  side_runner.cpp
  compare.cpp
  report.cpp
  run_file.cpp
  colorize.cpp
  texture.cpp
  png_writer.cpp
  query.cpp
)
target_include_directories(metro_core PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# sqrt() as one instruction: nothing reads errno, and the results are the same.
target_compile_options(metro_core PRIVATE ${METRO_WARNINGS} -fno-math-errno)
target_compile_definitions(metro_core PRIVATE METRO_VERSION="${PROJECT_VERSION}")
target_link_libraries(metro_core
  PUBLIC Threads::Threads TBB::tbb
  PRIVATE embree OpenVDB::openvdb hdf5::hdf5 PNG::PNG Boost::headers)
if(METRO_NATIVE)
  # No fused multiply-adds: GCC would contract a * b + c wherever the CPU has FMA, and the
  # results would then differ in the last bits from those of a portable build.
  target_compile_options(metro_core PRIVATE -march=native -ffp-contract=off)
endif()

# The command-line front, as a library too so that the tests can call its parser.
add_library(metro_cli STATIC
  cli/options.cpp
  cli/progress_bar.cpp
  cli/output.cpp
  cli/cmd_stats.cpp
  cli/cmd_compare.cpp
  cli/cmd_query.cpp
)
target_include_directories(metro_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_compile_options(metro_cli PRIVATE ${METRO_WARNINGS})
target_link_libraries(metro_cli PUBLIC metro_core Boost::program_options)

add_executable(metro cli/main.cpp)
set_target_properties(metro PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_compile_options(metro PRIVATE ${METRO_WARNINGS})
target_link_libraries(metro PRIVATE metro_cli)

# metro_core does all the work; the metro executable is a thin command-line front.
add_library(metro_core STATIC
  core/error.cpp
  core/cluster.cpp
  core/parse_number.cpp
  io/input_file.cpp
  io/detect_format.cpp
  io/read_ply.cpp
  io/range_grid.cpp
  io/read_off.cpp
  io/read_obj.cpp
  io/read_stl.cpp
  io/read_inventor.cpp
  io/read_raw.cpp
  io/transform.cpp
  io/alignment.cpp
  core/temp_dir.cpp
  ingest/union_find.cpp
  accumulate/exact_sum.cpp
  core/json.cpp
  ingest/mesh_stats.cpp
  ingest/ingest.cpp
  ingest/packed_file.cpp
  ingest/topology.cpp
  ingest/star_window.cpp
  ingest/triangle_store.cpp
  ingest/feature_edges.cpp
  core/memory_budget.cpp
  core/version.cpp
  sampling/sample_faces.cpp
  index/face_grid.cpp
  index/face_grid_cells.cpp
  index/embree_index.cpp
  accumulate/side_stats.cpp
  accumulate/bound_stats.cpp
  accumulate/percentiles.cpp
  index/nearest_index.cpp
  index/memory_index.cpp
  index/bin_query.cpp
  index/brick_index.cpp
  index/segment_index.cpp
  sampling/chunk.cpp
  compare/side_runner.cpp
  compare/verify.cpp
  compare/vertex_pass.cpp
  compare/vertex_stream.cpp
  compare/face_bounds.cpp
  compare/feature_side.cpp
  compare/compare_result.cpp
  pipeline/run_compare.cpp
  pipeline/rank_parts.cpp
  pipeline/disk_plan.cpp
  compare/report.cpp
  run/run_file.cpp
  run/run_file_read.cpp
  run/superblock.cpp
  run/run_lock.cpp
  answers/colorize.cpp
  answers/texture.cpp
  io/png_writer.cpp
  answers/query.cpp
  answers/html_mesh.cpp
  answers/html_report.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/html_assets_three.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/html_assets_js.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/html_assets_css.cpp
)
# The HTML report's JavaScript, embedded at build time: three.js r111 and its
# OrbitControls from Debian's libjs-three, and the page's own script and style.
find_file(METRO_THREE_JS three.min.js PATHS /usr/share/javascript/three NO_DEFAULT_PATH)
find_file(METRO_ORBIT_JS OrbitControls.js PATHS /usr/share/javascript/three/examples/js/controls NO_DEFAULT_PATH)
if(NOT METRO_THREE_JS OR NOT METRO_ORBIT_JS)
  message(FATAL_ERROR "three.js not found: install libjs-three (scripts/install-deps.sh)")
endif()
function(metro_embed out name)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DNAME=${name} "-DIN=${ARGN}" -DOUT=${out} -P ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    DEPENDS ${ARGN} ${PROJECT_SOURCE_DIR}/cmake/embed.cmake VERBATIM)
endfunction()
metro_embed(${CMAKE_CURRENT_BINARY_DIR}/html_assets_three.cpp kThreeJs ${METRO_THREE_JS} ${METRO_ORBIT_JS})
metro_embed(${CMAKE_CURRENT_BINARY_DIR}/html_assets_js.cpp kReportJs ${CMAKE_CURRENT_SOURCE_DIR}/answers/html_report.js)
metro_embed(${CMAKE_CURRENT_BINARY_DIR}/html_assets_css.cpp kReportCss ${CMAKE_CURRENT_SOURCE_DIR}/answers/html_report.css)
target_include_directories(metro_core PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${BLOSC_INCLUDE_DIR})
# sqrt() as one instruction: nothing reads errno, and the results are the same.
target_compile_options(metro_core PRIVATE ${METRO_WARNINGS} -fno-math-errno)
target_compile_definitions(metro_core PRIVATE METRO_VERSION="${PROJECT_VERSION}")
target_link_libraries(metro_core
  PUBLIC Threads::Threads TBB::tbb
  PRIVATE embree metro_openvdb_headers hdf5::hdf5 PNG::PNG Boost::headers ${BLOSC_LIBRARY})
if(MPI_C_FOUND)
  target_compile_definitions(metro_core PRIVATE METRO_HAVE_MPI)
  target_link_libraries(metro_core PRIVATE MPI::MPI_C)
endif()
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
  cli/stdin_input.cpp
)
target_include_directories(metro_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_compile_options(metro_cli PRIVATE ${METRO_WARNINGS})
target_link_libraries(metro_cli PUBLIC metro_core Boost::program_options)

# Big arrays in transparent huge pages (core/huge_pages.cpp replaces the global operator
# new): an opt-in of the executables that want it (metro and bench_sides), not of the
# library, so that the tests and other programs linking metro_core keep the standard one.
add_library(metro_huge_pages OBJECT core/huge_pages.cpp)
if(METRO_SANITIZE)  # AddressSanitizer brings its own operator new
  target_compile_definitions(metro_huge_pages PRIVATE METRO_NO_HUGE_PAGES)
endif()
target_compile_options(metro_huge_pages PRIVATE ${METRO_WARNINGS})

add_executable(metro cli/main.cpp $<TARGET_OBJECTS:metro_huge_pages>)
set_target_properties(metro PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_compile_options(metro PRIVATE ${METRO_WARNINGS})
target_link_libraries(metro PRIVATE metro_cli)

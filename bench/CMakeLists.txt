# Benchmark programs (docs/performance.md). Never timed assertions in tests.
add_executable(bench_sides bench_sides.cpp $<TARGET_OBJECTS:metro_huge_pages>)
target_include_directories(bench_sides PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(bench_sides PRIVATE metro_core)
set_target_properties(bench_sides PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(grid_vs_embree grid_vs_embree.cpp)
target_link_libraries(grid_vs_embree PRIVATE metro_core TBB::tbb)
set_target_properties(grid_vs_embree PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(read_mesh read_mesh.cpp)
target_link_libraries(read_mesh PRIVATE metro_core)
set_target_properties(read_mesh PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

# CGAL's bounded-error Hausdorff distance, the certified bound's peer (bench/hausdorff_cgal.sh
# builds it; libcgal-dev). Not in the default build: CGAL's headers take a minute.
find_package(CGAL QUIET)
if(CGAL_FOUND)
  add_executable(cgal_hausdorff EXCLUDE_FROM_ALL cgal_hausdorff.cpp)
  target_link_libraries(cgal_hausdorff PRIVATE CGAL::CGAL)
  set_target_properties(cgal_hausdorff PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endif()

# What a fresh page costs, in huge pages and in small ones (docs/performance.md).
add_executable(page_touch page_touch.cpp)
target_compile_options(page_touch PRIVATE ${METRO_WARNINGS})
set_target_properties(page_touch PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(grid_build grid_build.cpp)
target_link_libraries(grid_build PRIVATE metro_core TBB::tbb)
set_target_properties(grid_build PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(ingest_stages ingest_stages.cpp)
target_link_libraries(ingest_stages PRIVATE metro_core TBB::tbb)
set_target_properties(ingest_stages PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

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

# The generator of synthetic scans (datasets/README.md).
add_executable(metro_gen metro_gen.cpp)
target_compile_options(metro_gen PRIVATE ${METRO_WARNINGS})
set_target_properties(metro_gen PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

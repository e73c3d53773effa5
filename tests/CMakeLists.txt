# One GoogleTest executable; each test_*.cpp mirrors a module of src/.
add_executable(metro_tests
  test_exact_sum.cpp
  test_side_stats.cpp
  test_readers.cpp
  test_external_sort.cpp
  test_union_find.cpp
  test_ingest.cpp
  test_options.cpp
  test_cli.cpp
  test_point_triangle.cpp
  test_rng.cpp
  test_sample_faces.cpp
  test_face_grid.cpp
  test_brick_index.cpp
  test_side_runner.cpp
  test_vertex_pass.cpp
  test_compare.cpp
  test_run_file.cpp
  test_query.cpp
  test_colorize.cpp
  test_texture.cpp
  test_mesh_stats.cpp
  test_report.cpp
  test_bounds.cpp
  test_percentiles.cpp
  test_partial_overlap.cpp
  test_feature_edges.cpp
  test_environment.cpp
)
# metro under mpirun: with MPI only (CI installs it: scripts/install-deps.sh).
if(MPI_C_FOUND)
  target_sources(metro_tests PRIVATE test_distributed.cpp)
endif()
target_compile_options(metro_tests PRIVATE ${METRO_WARNINGS} -Wno-conversion -Wno-old-style-cast)
target_compile_definitions(metro_tests PRIVATE
  METRO_EXE="$<TARGET_FILE:metro>"
  METRO_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  METRO_GEN_EXE="$<TARGET_FILE:metro_gen>"
  METRO_PYTHON="/usr/bin/python3")
target_include_directories(metro_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(metro_tests PRIVATE metro_cli embree hdf5::hdf5 TBB::tbb GTest::gtest GTest::gtest_main)
add_dependencies(metro_tests metro metro_gen)

include(GoogleTest)
# Sanitized builds: HDF5 keeps a small allocation past an error exit (its atexit cleanup
# is off in metro), which LeakSanitizer would report: suppressed, nothing else.
set(_test_env "")
if(METRO_SANITIZE)
  set(_test_env "LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/scripts/lsan.supp:print_suppressions=0")
endif()
gtest_discover_tests(metro_tests
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 600 ENVIRONMENT "${_test_env}")

# The layering of src/ and include/ (docs/architecture.md): no stage includes a higher one,
# no include cycle.
add_test(NAME Layering COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_layering.py ${PROJECT_SOURCE_DIR})

# The HTML report in headless Chromium (tests/html_report_test.py): from a comparison of
# the bunny (datasets; skipped without them) and from a run file of generated meshes.
foreach(_case bunny run)
  add_test(NAME HtmlReport.${_case}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/html_report_test.py $<TARGET_FILE:metro>
            $<TARGET_FILE:metro_gen> ${_case} ${CMAKE_CURRENT_BINARY_DIR}/html_${_case})
  set_tests_properties(HtmlReport.${_case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 ENVIRONMENT "${_test_env}")
endforeach()

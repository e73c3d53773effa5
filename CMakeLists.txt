cmake_minimum_required(VERSION 3.18)
# HDF5's CMake module needs the C language enabled.
project(metro VERSION 0.6.15 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(METRO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(METRO_BUILD_BENCH "Build the benchmark programs of bench/" ON)
option(METRO_NATIVE "Compile for the build machine's CPU (-march=native)" OFF)
# ASan + UBSan (scripts/test.sh --sanitize): every target, errors fatal.
option(METRO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(METRO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# libFuzzer harnesses (scripts/fuzz.sh): clang only; every target instrumented for
# coverage, with ASan + UBSan, the harnesses linked with libFuzzer's main.
option(METRO_FUZZ "Build the libFuzzer harnesses of fuzz/ (clang)" OFF)
if(METRO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "METRO_FUZZ needs clang: CC=clang CXX=clang++ cmake -DMETRO_FUZZ=ON ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# OpenVDB ships a find module, not a config package; Debian installs it here.
file(GLOB _openvdb_module_dirs
  /usr/lib/*/cmake/OpenVDB /usr/lib/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB)
list(APPEND CMAKE_MODULE_PATH ${_openvdb_module_dirs})

find_package(Threads REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenVDB REQUIRED)
# The grid uses OpenVDB's tree nodes, which are templates in its headers, and none of
# libopenvdb (src/index/face_grid.cpp): the headers alone, so that the library is not
# loaded at every start (47 ms of symbol binding; docs/performance.md).
add_library(metro_openvdb_headers INTERFACE)
foreach(_t OpenVDB::openvdb Imath::Imath IlmBase::Half)
  if(TARGET ${_t})
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc)
      target_include_directories(metro_openvdb_headers SYSTEM INTERFACE ${_inc})
    endif()
  endif()
endforeach()
get_target_property(_openvdb_defs OpenVDB::openvdb INTERFACE_COMPILE_DEFINITIONS)
if(_openvdb_defs)
  target_compile_definitions(metro_openvdb_headers INTERFACE ${_openvdb_defs})
endif()
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Boost REQUIRED COMPONENTS program_options)
find_package(TBB REQUIRED)
find_package(PNG REQUIRED)
# Blosc packs the external sorts' runs (src/ingest/packed_file.cpp); OpenVDB needs it too.
find_path(BLOSC_INCLUDE_DIR blosc.h REQUIRED)
find_library(BLOSC_LIBRARY blosc REQUIRED)
# Open MPI (docs/distributed.md): one binary that runs alone and under mpirun. Optional: a
# build without it runs alone only.
option(METRO_MPI "Build with MPI when it is found (mpirun -np N metro ...)" ON)
if(METRO_MPI)
  find_package(MPI COMPONENTS C)
endif()

set(METRO_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                   -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wconversion
                   -Wno-sign-conversion)

add_subdirectory(src)
add_subdirectory(datasets)
if(METRO_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(METRO_FUZZ)
  add_subdirectory(fuzz)
endif()
if(METRO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

cmake_minimum_required(VERSION 3.18)
project(scanquad VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(SCANQUAD_WERROR "Treat warnings as errors" ON)
option(SCANQUAD_TESTS "Build the C++ tests" ON)
# Batches of sources compiled as one unit, so that Eigen, nanoflann, pybind11 and GoogleTest are
# instantiated once per batch: the sanitizer build from scratch took 0.70 of the time on 2 cores
# (178 s against 253 s). Two batches per large target, one per core. OFF: an edit rebuilds one file.
option(SCANQUAD_UNITY "Compile each target's sources in unity batches" ON)
set(SCANQUAD_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined")

set(SCANQUAD_ADDON_DIR ${CMAKE_SOURCE_DIR}/addon/scanquad)
# Where the compiled module lands: the add-on package by default; a private folder for parallel builds.
set(SCANQUAD_MODULE_DIR ${SCANQUAD_ADDON_DIR} CACHE PATH "Output folder of scanquad/_native*.so")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
# Debian's OpenSubdiv CMake config names a static library the package lacks: find it by hand.
find_path(OPENSUBDIV_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
find_library(OPENSUBDIV_CPU_LIBRARY osdCPU REQUIRED)
add_library(OpenSubdiv::osdCPU SHARED IMPORTED)
set_target_properties(OpenSubdiv::osdCPU PROPERTIES
  IMPORTED_LOCATION ${OPENSUBDIV_CPU_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${OPENSUBDIV_INCLUDE_DIR})

set(SCANQUAD_WARNINGS -Wall -Wextra -Wpedantic)
if(SCANQUAD_WERROR)
  list(APPEND SCANQUAD_WARNINGS -Werror)
endif()
if(SCANQUAD_SANITIZE)
  add_compile_options(-fsanitize=${SCANQUAD_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${SCANQUAD_SANITIZE})
endif()
# libFuzzer harnesses (native/fuzz/, docs/robustness.md): clang only; everything in this build
# gets coverage, ASan and UBSan (with float-cast-overflow, which clang leaves out of "undefined");
# the targets fuzz_pipeline and fuzz_readers link libFuzzer.
option(SCANQUAD_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
if(SCANQUAD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SCANQUAD_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow)
endif()

# The core: one file pair per stage of the paper.
add_library(scanquad_core STATIC
  native/src/progress.cpp
  native/src/input.cpp
  native/src/kdtree.cpp
  native/src/principal_axes.cpp
  native/src/leaf_fit.cpp
  native/src/tiles.cpp
  native/src/knn.cpp
  native/src/interconnect.cpp
  native/src/surface_graph.cpp
  native/src/fillup.cpp
  native/src/components.cpp
  native/src/genus_estimate.cpp
  native/src/mesh_check.cpp
  native/src/predicates.cpp
  native/src/triangle_intersection.cpp
  native/src/self_intersection.cpp
  native/src/pipeline.cpp
  native/src/smoothing.cpp
  native/src/orientation.cpp
  native/src/singularity.cpp
  native/src/untangle.cpp
  native/src/corners.cpp
  native/src/reconnect.cpp
  native/src/subdivision.cpp
  native/src/point_io.cpp)
target_include_directories(scanquad_core PUBLIC native/src)
set_target_properties(scanquad_core PROPERTIES UNITY_BUILD ${SCANQUAD_UNITY} UNITY_BUILD_BATCH_SIZE 10)
# Its index type lives in an anonymous namespace that GCC refuses inside another file's unit.
set_source_files_properties(native/src/knn.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# The predicates' error bounds assume one rounding per operation: no fused multiply-adds.
set_source_files_properties(native/src/predicates.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON
  COMPILE_OPTIONS -ffp-contract=off)
# Eigen and the standard headers every stage uses, compiled once (they dominate the build time).
target_precompile_headers(scanquad_core PRIVATE <Eigen/Dense> <algorithm> <cmath> <cstdint> <vector>)
target_link_libraries(scanquad_core PUBLIC Eigen3::Eigen PRIVATE nanoflann::nanoflann OpenSubdiv::osdCPU)
target_compile_options(scanquad_core PRIVATE ${SCANQUAD_WARNINGS})

# The Python module, built into the add-on package.
set(PYBIND11_FINDPYTHON ON CACHE BOOL "" FORCE)
find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(scanquad_native
  native/python/module.cpp
  native/python/bind_pipeline.cpp
  native/python/bind_check.cpp
  native/python/bind_self_intersection.cpp
  native/python/bind_optimisation.cpp
  native/python/bind_io.cpp)
target_link_libraries(scanquad_native PRIVATE scanquad_core)
set_target_properties(scanquad_native PROPERTIES UNITY_BUILD ${SCANQUAD_UNITY} UNITY_BUILD_BATCH_SIZE 0)
target_compile_options(scanquad_native PRIVATE ${SCANQUAD_WARNINGS})
set_target_properties(scanquad_native PROPERTIES
  OUTPUT_NAME _native
  LIBRARY_OUTPUT_DIRECTORY ${SCANQUAD_MODULE_DIR}
  LIBRARY_OUTPUT_DIRECTORY_RELEASE ${SCANQUAD_MODULE_DIR}
  LIBRARY_OUTPUT_DIRECTORY_DEBUG ${SCANQUAD_MODULE_DIR}
  LIBRARY_OUTPUT_DIRECTORY_RELWITHDEBINFO ${SCANQUAD_MODULE_DIR}
  BUILD_RPATH "$ORIGIN/lib"
  INSTALL_RPATH "$ORIGIN/lib")
# Old-style RPATH: it also applies to the bundled libraries' own dependencies (libgomp of libosdCPU).
target_link_options(scanquad_native PRIVATE "LINKER:--disable-new-dtags")

# The benchmark program (prints figures; never part of the tests).
add_executable(scanquad_benchmark native/bench/benchmark.cpp)
target_link_libraries(scanquad_benchmark PRIVATE scanquad_core)
target_compile_options(scanquad_benchmark PRIVATE ${SCANQUAD_WARNINGS})
add_executable(scanquad_bench_self_intersection native/bench/self_intersection.cpp)
target_link_libraries(scanquad_bench_self_intersection PRIVATE scanquad_core)
target_compile_options(scanquad_bench_self_intersection PRIVATE ${SCANQUAD_WARNINGS})

if(SCANQUAD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB SCANQUAD_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/cpp/*.cpp)
  if(SCANQUAD_TEST_SOURCES)
    add_executable(scanquad_tests ${SCANQUAD_TEST_SOURCES})
    target_link_libraries(scanquad_tests PRIVATE scanquad_core GTest::gtest GTest::gtest_main)
    target_compile_options(scanquad_tests PRIVATE ${SCANQUAD_WARNINGS})
    set_target_properties(scanquad_tests PROPERTIES UNITY_BUILD ${SCANQUAD_UNITY} UNITY_BUILD_BATCH_SIZE 11)
    target_precompile_headers(scanquad_tests PRIVATE <gtest/gtest.h> <Eigen/Dense> <algorithm> <cmath> <vector>)
    include(GoogleTest)
    gtest_discover_tests(scanquad_tests DISCOVERY_TIMEOUT 60)
  endif()
endif()

# The fuzz harnesses: with libFuzzer (SCANQUAD_FUZZ), and always as <harness>_replay, a plain
# main() that replays tests/fuzz_corpus/<harness>/ (seeds and fixed findings) as a ctest.
foreach(harness fuzz_pipeline fuzz_readers)
  if(SCANQUAD_FUZZ)
    add_executable(${harness} native/fuzz/${harness}.cpp)
    target_link_libraries(${harness} PRIVATE scanquad_core)
    target_link_options(${harness} PRIVATE -fsanitize=fuzzer)
  endif()
  if(SCANQUAD_TESTS)
    add_executable(${harness}_replay native/fuzz/${harness}.cpp native/fuzz/replay_main.cpp)
    target_link_libraries(${harness}_replay PRIVATE scanquad_core)
    target_compile_options(${harness}_replay PRIVATE ${SCANQUAD_WARNINGS})
    add_test(NAME ${harness}_corpus COMMAND ${harness}_replay ${CMAKE_SOURCE_DIR}/tests/fuzz_corpus/${harness})
  endif()
endforeach()

include(${CMAKE_SOURCE_DIR}/addon/package.cmake OPTIONAL)

cmake_minimum_required(VERSION 3.20)
project(prism VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# Nothing reads errno after a math call, and with errno off the compiler may run sqrt on vectors
# (the relight's batched light samples). Results are unchanged: only the errno side effect goes.
add_compile_options(-fno-math-errno)

option(PRISM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PRISM_BUILD_BENCH "Build the benchmarks" ON)
# scripts/test.sh --sanitize and scripts/fuzz.sh, each in a build folder of its own: sanitized
# objects must not mix with the Release build CI tests.
option(PRISM_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PRISM_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang only)" OFF)
option(PRISM_PYTHON "Build the prism Python module (pybind11, numpy: docs/python.md)" ON)
# The Python module is a shared object that links the same static libraries as the executable.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# UB is not recovered from, so a test that hits it fails instead of printing and passing.
set(PRISM_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
if(PRISM_SANITIZE)
  add_compile_options(${PRISM_SANITIZER_FLAGS} -g)
  add_link_options(-fsanitize=address,undefined)
endif()
if(PRISM_SANITIZE OR PRISM_FUZZ)
  # Linked into every target defined below (tests/sanitizer/lsan_suppressions.cpp says why).
  add_library(prism_lsan_suppressions OBJECT tests/sanitizer/lsan_suppressions.cpp)
  link_libraries(prism_lsan_suppressions)
endif()
if(PRISM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PRISM_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  # Coverage feedback in every library the harnesses reach; only the harnesses link libFuzzer's main.
  add_compile_options(${PRISM_SANITIZER_FLAGS} -fsanitize=fuzzer-no-link -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# OpenImageIO's and OpenColorIO's CMake configs are broken on Debian 12 (see docs/architecture.md);
# their pkg-config files are correct.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO)
pkg_check_modules(MUPARSER REQUIRED IMPORTED_TARGET muparser)
# EXR zip chunks are (de)compressed with libdeflate, not zlib (core/exr_zip.h says why).
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# prism view's HTTP server (viewer/); Debian builds cpp-httplib as a library with a pkg-config file.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(embree 3 CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(nanoflann CONFIG REQUIRED PATHS /usr/share/nanoflann/cmake)
find_package(OpenEXR CONFIG REQUIRED)
find_package(Threads REQUIRED)
# Header-only: Beast, the viewer's WebSocket (viewer/live.h).
find_package(Boost 1.74 REQUIRED)

# Where the binaries find the shipped OCIO config when $OCIO is unset.
set(PRISM_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

add_subdirectory(core)
add_subdirectory(renderer)
add_subdirectory(nodes)
add_subdirectory(viewer)
add_subdirectory(cli)
if(PRISM_PYTHON AND NOT PRISM_FUZZ AND NOT PRISM_SANITIZE)
  add_subdirectory(python)
endif()

if(PRISM_BUILD_TESTS OR PRISM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(PRISM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PRISM_BUILD_BENCH)
  add_subdirectory(bench)
endif()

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

# OpenImageIO's and OpenColorIO's CMake configs are broken on Debian 12 (see docs/architecture.md);
# their pkg-config files are correct.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO)
find_package(embree 3 CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)

# Where the binaries find the shipped OCIO config when $OCIO is unset.
set(PRISM_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

add_subdirectory(core)
add_subdirectory(renderer)
add_subdirectory(nodes)
add_subdirectory(cli)

if(PRISM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PRISM_BUILD_BENCH)
  add_subdirectory(bench)
endif()

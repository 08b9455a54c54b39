find_package(GTest REQUIRED)
include(GoogleTest)

# Every tests/test_*.cpp is one test program; gtest_discover_tests makes each TEST a ctest test.
file(GLOB PRISM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_library(prism_test_support STATIC support.cpp)
target_include_directories(prism_test_support PUBLIC ${PROJECT_SOURCE_DIR})
# The tests also use OpenImageIO directly (to read and write PNGs around the prism binary).
target_link_libraries(prism_test_support PUBLIC prism_render_node GTest::gtest PkgConfig::OIIO)
target_compile_definitions(prism_test_support PUBLIC
  PRISM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PRISM_BINARY="$<TARGET_FILE:prism>")

foreach(src ${PRISM_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE prism_test_support GTest::gtest_main)
  add_dependencies(${name} prism)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60)
endforeach()

# Compositing ops without the renderer: this program links prism_nodes alone, so it stops
# linking the day a compositing op needs the renderer (or Embree).
add_executable(test_compositing_alone standalone/test_compositing_alone.cpp)
target_link_libraries(test_compositing_alone PRIVATE prism_nodes GTest::gtest_main)
gtest_discover_tests(test_compositing_alone WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60)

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

# Under PRISM_SANITIZE every test runs with these options (the prism binary a test starts inherits
# them). OpenImageIO 2.4's TextureSystem::destroy deletes through a base pointer of the wrong size
# (new-delete-type-mismatch, in OIIO, not prism). ASan has no suppression for that report, only the
# flag that turns the check off in the whole process, so only the programs that render textures
# get it.
set(PRISM_ASAN_OPTIONS "detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1")
set(PRISM_TEXTURE_TESTS test_cli_render test_dof test_hardening_files)
set(PRISM_TEST_PROPERTIES "")

foreach(src ${PRISM_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE prism_test_support GTest::gtest_main)
  add_dependencies(${name} prism)
  if(PRISM_SANITIZE)
    set(asan "${PRISM_ASAN_OPTIONS}")
    if(name IN_LIST PRISM_TEXTURE_TESTS)
      # Full malloc stacks: the OIIO frame that tests/sanitizer/lsan_suppressions.cpp names is
      # below libstdc++, which the fast unwinder cannot walk through.
      string(APPEND asan ":new_delete_type_mismatch=0:fast_unwind_on_malloc=0")
    endif()
    set(PRISM_TEST_PROPERTIES PROPERTIES ENVIRONMENT "ASAN_OPTIONS=${asan}")
  endif()
  gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60
                       ${PRISM_TEST_PROPERTIES})
endforeach()
target_link_libraries(test_regressions PRIVATE prism_fuzz_targets)
target_link_libraries(test_view PRIVATE prism_viewer PkgConfig::HTTPLIB)
target_link_libraries(test_view_history PRIVATE prism_viewer PkgConfig::HTTPLIB)
target_link_libraries(test_kept PRIVATE prism_viewer)

# Compositing ops without the renderer: this program links prism_nodes alone, so it stops
# linking the day a compositing op needs the renderer (or Embree).
add_executable(test_compositing_alone standalone/test_compositing_alone.cpp)
target_link_libraries(test_compositing_alone PRIVATE prism_nodes GTest::gtest_main)
gtest_discover_tests(test_compositing_alone WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60)

# prism view in a real browser (tests/browser/*.test.js, node's test runner): Debian's chromium,
# headless, driven by puppeteer-core from npm, pinned by tests/browser/package-lock.json and
# installed by scripts/build.sh (npm ci). Each file starts one `prism view` and one browser.
find_program(PRISM_NODE node REQUIRED)
file(GLOB PRISM_BROWSER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/browser/*.test.js)
foreach(js ${PRISM_BROWSER_TESTS})
  get_filename_component(name ${js} NAME)
  string(REPLACE ".test.js" "" name ${name})
  add_test(NAME browser_${name} COMMAND ${PRISM_NODE} --test ${js} WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/browser)
  set_tests_properties(browser_${name} PROPERTIES TIMEOUT 300
    ENVIRONMENT "PRISM_BINARY=$<TARGET_FILE:prism>;PRISM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()

# The Python API (tests/python, pytest from Debian's python3-pytest) against the prism binary it
# wraps, with the module built into build/python.
if(TARGET prism_python)
  add_test(NAME python_api COMMAND ${PRISM_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_api PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PRISM_PYTHON_DIR};PRISM_BINARY=$<TARGET_FILE:prism>;PRISM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()

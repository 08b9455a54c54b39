# What one input does, shared by the harnesses and tests/test_regressions.cpp (which replays
# every input that ever crashed a harness in the ordinary build).
add_library(prism_fuzz_targets STATIC targets.cpp)
target_include_directories(prism_fuzz_targets PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_fuzz_targets PUBLIC prism_render_node prism_viewer prism_farm_script)
target_compile_definitions(prism_fuzz_targets PRIVATE PRISM_GRAPHS_DIR="${PROJECT_SOURCE_DIR}/graphs")

if(PRISM_FUZZ)
  foreach(name scene graph exr obj dot request farm)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE prism_fuzz_targets)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

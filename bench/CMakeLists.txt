# Every bench/bench_*.cpp is one timed harness (medians and ratios, see docs/performance.md).
file(GLOB PRISM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${PRISM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE prism_render_node)
  target_compile_definitions(${name} PRIVATE PRISM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
target_link_libraries(bench_view_display PRIVATE prism_viewer)

# Not a timed harness: Schlick against exact Fresnel, a CSV for bench/fresnel_error.gp.
add_executable(fresnel_error fresnel_error.cpp)
target_include_directories(fresnel_error PRIVATE ${PROJECT_SOURCE_DIR})

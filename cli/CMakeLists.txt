# The farm's batch scripts and their checks, apart so that the fuzzing harnesses link them too.
add_library(prism_farm_script STATIC farm_script.cpp)
target_include_directories(prism_farm_script PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_farm_script PUBLIC prism_core)

add_executable(prism main.cpp commands.cpp graph_commands.cpp farm.cpp tiles.cpp view.cpp)
target_include_directories(prism PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(prism PRIVATE prism_render_node prism_viewer prism_farm_script CLI11::CLI11)

add_executable(prism main.cpp commands.cpp graph_commands.cpp farm.cpp tiles.cpp view.cpp)
target_include_directories(prism PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(prism PRIVATE prism_render_node prism_viewer CLI11::CLI11)

# `import prism` (docs/python.md): pybind11 and pybind11-json from Debian, for Debian's Python
# (/usr/bin/python3, whose numpy is python3-numpy), whatever other python3 is first on the PATH.
if(NOT PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the Python the prism module is built for")
endif()
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(prism_python MODULE module.cpp python_op.cpp)
set_target_properties(prism_python PROPERTIES OUTPUT_NAME prism LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(prism_python PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_python PRIVATE prism_render_node prism_viewer TBB::tbb)
# The stubs beside the module, where editors and type checkers look for them.
add_custom_command(TARGET prism_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/prism.pyi ${CMAKE_CURRENT_BINARY_DIR}/prism.pyi)
set(PRISM_PYTHON_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)
set(PRISM_PYTHON_EXECUTABLE ${PYTHON_EXECUTABLE} PARENT_SCOPE)

add_library(prism_core STATIC
  camera.cpp
  color.cpp
  graph/engine.cpp
  graph/graph.cpp
  graph/op.cpp
  image.cpp
  image_io.cpp
  json_reader.cpp
  lights.cpp
  progress.cpp
  shading/ambient.cpp
  shading/blinn.cpp
  shading/blinn_phong.cpp
  shading/constant.cpp
  shading/cook_torrance.cpp
  shading/lambert.cpp
  shading/oren_nayar.cpp
  shading/phong.cpp
  shading/plastic.cpp
  shading/ward.cpp
  shading/registry.cpp
)
target_include_directories(prism_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(prism_core PRIVATE PRISM_DATA_DIR="${PRISM_DATA_DIR}")
target_link_libraries(prism_core PUBLIC
  glm::glm nlohmann_json::nlohmann_json TBB::tbb
  OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::OIIO PkgConfig::OCIO)

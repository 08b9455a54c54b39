add_library(prism_core STATIC
  animation.cpp
  blender.cpp
  camera.cpp
  color.cpp
  cryptomatte.cpp
  exr_deep.cpp
  exr_header.cpp
  exr_read.cpp
  exr_write.cpp
  exr_zip.cpp
  files.cpp
  frames.cpp
  graph/engine.cpp
  graph/graph.cpp
  graph/kept.cpp
  graph/op.cpp
  image.cpp
  image_io.cpp
  output_path.cpp
  json_reader.cpp
  lights.cpp
  memory.cpp
  oiio.cpp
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
  shading/principled.cpp
  shading/reflection.cpp
  shading/ward.cpp
  shading/registry.cpp
)
target_include_directories(prism_core PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(prism_core PRIVATE PRISM_DATA_DIR="${PRISM_DATA_DIR}")
target_link_libraries(prism_core PUBLIC
  glm::glm nlohmann_json::nlohmann_json TBB::tbb
  OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::OCIO ${CMAKE_DL_LIBS}
  PRIVATE PkgConfig::DEFLATE)

# OpenImageIO lives in a module loaded on first use (core/oiio.h says why); the build records
# where it put the module so binaries run from the build tree find it.
add_library(prism_oiio MODULE oiio_module.cpp exr_header.cpp)
target_include_directories(prism_oiio PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_oiio PRIVATE PkgConfig::OIIO)
set_target_properties(prism_oiio PROPERTIES CXX_VISIBILITY_PRESET hidden)
add_dependencies(prism_core prism_oiio)
target_compile_definitions(prism_core PRIVATE PRISM_OIIO_MODULE_PATH="$<TARGET_FILE:prism_oiio>")

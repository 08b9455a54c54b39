add_library(prism_renderer STATIC
  embree_scene.cpp
  integrator.cpp
  motion.cpp
  passes.cpp
  photon_map.cpp
  plan.cpp
  render.cpp
  scene.cpp
  shutter.cpp
  textures.cpp
)
target_link_libraries(prism_renderer PUBLIC prism_core embree tinyobjloader::tinyobjloader PRIVATE nanoflann::nanoflann)

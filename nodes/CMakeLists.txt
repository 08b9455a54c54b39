# One file per op; registry.cpp lists them explicitly (see nodes.h for why).
add_library(prism_nodes STATIC
  add.cpp
  clamp.cpp
  colorspace.cpp
  constant.cpp
  divide.cpp
  dof/blur.cpp
  dof/defocus.cpp
  dof/gather.cpp
  dof/kernel.cpp
  dof/layered.cpp
  dof/push_pull.cpp
  fresnel_mix.cpp
  grade.cpp
  light_mix.cpp
  mix.cpp
  multiply.cpp
  over.cpp
  pixel_op.cpp
  read.cpp
  registry.cpp
  relight.cpp
  relight_core.cpp
  render.cpp
  shuffle.cpp
  subtract.cpp
  write.cpp
  zdefocus.cpp
)
target_include_directories(prism_nodes PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_nodes PUBLIC prism_core prism_renderer)

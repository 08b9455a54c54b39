# One file per op; registry.cpp lists them explicitly (see nodes.h for why).
#
# prism_nodes holds the compositing ops and links core alone: reading, combining and relighting
# passes needs no ray tracer. Only the render op needs the renderer (and so Embree); it lives in
# prism_render_node with the registry, which lists it among the built-in ops.
add_library(prism_nodes STATIC
  add.cpp
  algorithm.cpp
  blur.cpp
  clamp.cpp
  colorspace.cpp
  constant.cpp
  crop.cpp
  cryptomatte.cpp
  divide.cpp
  dof/auto.cpp
  dof/blur.cpp
  dof/defocus.cpp
  dof/gather.cpp
  dof/kernel.cpp
  dof/layered.cpp
  dof/push_pull.cpp
  dof/reflection.cpp
  expression.cpp
  file_stamp.cpp
  fixnan.cpp
  fresnel_mix.cpp
  grade.cpp
  light_mix.cpp
  median.cpp
  mix.cpp
  motion/vectorblur.cpp
  multiply.cpp
  over.cpp
  pixel_op.cpp
  premultiply.cpp
  read.cpp
  reformat.cpp
  relight.cpp
  relight/bounce.cpp
  relight/fit.cpp
  relight/kernel.cpp
  relight/parse.cpp
  relight/planes.cpp
  relight/screen_shadows.cpp
  shuffle.cpp
  subtract.cpp
  transform.cpp
  vectorblur.cpp
  write.cpp
  zdefocus.cpp
)
target_include_directories(prism_nodes PUBLIC ${PROJECT_SOURCE_DIR})
# muparser evaluates the expression op's formulas (nodes/expression.cpp).
target_link_libraries(prism_nodes PUBLIC prism_core PRIVATE PkgConfig::MUPARSER)

add_library(prism_render_node STATIC
  registry.cpp
  render.cpp
)
target_link_libraries(prism_render_node PUBLIC prism_nodes prism_renderer)

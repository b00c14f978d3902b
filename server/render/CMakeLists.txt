# The only module that includes Vulkan: device context, device memory, the half-angle slicer.
add_library(penumbra_render
  src/context.cpp
  src/device_memory.cpp
  src/bricks.cpp
  src/volume_tiles.cpp
  src/slicing.cpp
  src/error_estimate.cpp
  src/tf_tables.cpp
  src/labels.cpp
  src/renderer.cpp
  src/plan_frame.cpp
  src/render_frame.cpp
  src/lights.cpp
  src/fields.cpp
  src/provenance.cpp)
add_library(penumbra::render ALIAS penumbra_render)
target_include_directories(penumbra_render PUBLIC include)
target_link_libraries(penumbra_render
  PUBLIC penumbra::scene penumbra::image
  PRIVATE penumbra::diffusion
  PRIVATE Vulkan::Vulkan penumbra::shaders penumbra::shared_math penumbra::warnings)
target_compile_definitions(penumbra_render PRIVATE VULKAN_HPP_NO_CONSTRUCTORS
  PENUMBRA_VERSION="${PROJECT_VERSION}")

# Math shared verbatim by the shaders and the C++ code (phase, optics, camera, GPU structs).
add_library(penumbra_shared_math INTERFACE)
add_library(penumbra::shared_math ALIAS penumbra_shared_math)
target_include_directories(penumbra_shared_math INTERFACE common)
target_link_libraries(penumbra_shared_math INTERFACE glm::glm)

file(GLOB shared_glsl CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.glsl)
penumbra_embed_shaders(TARGET penumbra_shaders
  SOURCES light_pass.comp eye_pass.comp light_grid.comp
  INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/common
  DEPENDS ${shared_glsl})
add_library(penumbra::shaders ALIAS penumbra_shaders)

# Scenes resolved against their volume: the frame setup both renderers read (camera, lights,
# transfer function tables, clip box, surfaces) and phase.mie resolved into its table.
add_library(penumbra_scene src/frame_setup.cpp src/label_setup.cpp src/phase_resolve.cpp)
add_library(penumbra::scene ALIAS penumbra_scene)
target_include_directories(penumbra_scene PUBLIC include)
target_link_libraries(penumbra_scene PUBLIC penumbra::formats penumbra::store penumbra::protocol
  penumbra::mie glm::glm PRIVATE penumbra::warnings penumbra::shared_math)

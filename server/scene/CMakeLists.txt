# Volumes in host memory, builtin volumes, and scenes resolved against their volume.
add_library(penumbra_scene src/volume.cpp src/builtin_volumes.cpp src/frame_setup.cpp)
add_library(penumbra::scene ALIAS penumbra_scene)
target_include_directories(penumbra_scene PUBLIC include)
target_link_libraries(penumbra_scene PUBLIC penumbra::protocol glm::glm PRIVATE penumbra::warnings)

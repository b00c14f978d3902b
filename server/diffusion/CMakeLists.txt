# Multiple scattering's diffuse light (issue 18): flux-limited diffusion on a coarse grid, shared
# by the slicer (render) and the CPU reference.
add_library(penumbra_diffusion src/diffusion.cpp)
add_library(penumbra::diffusion ALIAS penumbra_diffusion)
target_include_directories(penumbra_diffusion PUBLIC include)
target_link_libraries(penumbra_diffusion PUBLIC penumbra::scene
  PRIVATE penumbra::shared_math Threads::Threads penumbra::warnings)

# The double-precision CPU reference integrator (ground truth for tests and benchmarks).
add_library(penumbra_reference src/medium.cpp src/reference.cpp src/path_tracer.cpp)
add_library(penumbra::reference ALIAS penumbra_reference)
target_include_directories(penumbra_reference PUBLIC include)
target_link_libraries(penumbra_reference PUBLIC penumbra::scene penumbra::image penumbra::diffusion
  PRIVATE penumbra::shared_math Threads::Threads penumbra::warnings)

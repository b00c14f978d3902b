# Lorenz-Mie phase functions: the solver, spectral integration into sRGB channel tables, user
# tables resampled for the GPU. Plain C++ (no Vulkan): the renderer asks it for tables.
add_library(penumbra_mie
  src/lorenz_mie.cpp
  src/optics_data.cpp
  src/spectral_phase.cpp
  src/table_grid.cpp
  src/gpu_table.cpp)
add_library(penumbra::mie ALIAS penumbra_mie)
target_include_directories(penumbra_mie PUBLIC include)
target_link_libraries(penumbra_mie
  PUBLIC penumbra::protocol
  PRIVATE penumbra::shared_math nlohmann_json::nlohmann_json Threads::Threads penumbra::warnings)

# The rendering service: volume resolution, the bounded render queue and its one worker,
# encoding, the frame cache, metrics. No HTTP here.
add_library(penumbra_service src/render_service.cpp src/metrics.cpp)
add_library(penumbra::service ALIAS penumbra_service)
target_include_directories(penumbra_service PUBLIC include)
target_link_libraries(penumbra_service PUBLIC penumbra::render penumbra::scene penumbra::image
  penumbra::protocol PRIVATE nlohmann_json::nlohmann_json Threads::Threads penumbra::warnings)

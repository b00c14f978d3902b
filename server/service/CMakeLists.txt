# The rendering service: volume resolution, encoding, the frame cache, metrics (render_service);
# the bounded render queue, its one worker and the store's reader (render_queue). No HTTP here.
add_library(penumbra_service src/render_service.cpp src/render_queue.cpp src/metrics.cpp)
add_library(penumbra::service ALIAS penumbra_service)
target_include_directories(penumbra_service PUBLIC include)
target_link_libraries(penumbra_service PUBLIC penumbra::render penumbra::scene penumbra::image
  penumbra::protocol PRIVATE nlohmann_json::nlohmann_json Threads::Threads penumbra::warnings)

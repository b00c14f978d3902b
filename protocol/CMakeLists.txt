# Plain C++ and JSON: shared by the server and the C++ clients; no GPU, no HTTP.
add_library(penumbra_protocol src/scene.cpp src/scene_json.cpp src/json_text.cpp src/api.cpp src/phase_table.cpp src/labels.cpp src/volume_meta.cpp)
add_library(penumbra::protocol ALIAS penumbra_protocol)
target_include_directories(penumbra_protocol PUBLIC include)
target_link_libraries(penumbra_protocol PUBLIC nlohmann_json::nlohmann_json PRIVATE penumbra::warnings)

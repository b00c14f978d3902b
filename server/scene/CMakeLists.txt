# Volumes in host memory, builtin volumes, and scenes resolved against their volume.
# Content hashes (SHA-256) come from OpenSSL's EVP API; NRRD gzip encoding from zlib.
find_package(OpenSSL REQUIRED)
find_package(ZLIB REQUIRED)

add_library(penumbra_scene src/volume.cpp src/builtin_volumes.cpp src/frame_setup.cpp
  src/loaders.cpp src/nrrd.cpp)
add_library(penumbra::scene ALIAS penumbra_scene)
target_include_directories(penumbra_scene PUBLIC include)
target_link_libraries(penumbra_scene PUBLIC penumbra::protocol glm::glm PRIVATE penumbra::warnings
  OpenSSL::Crypto ZLIB::ZLIB)

# The volume store: files under the data directory with JSON headers.
target_sources(penumbra_scene PRIVATE src/volume_store.cpp src/volume_file.cpp)
target_link_libraries(penumbra_scene PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto)

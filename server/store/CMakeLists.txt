# What the daemon keeps on disk: the volume store (content-addressed files with JSON headers
# under the data directory, a host cache in front) and the phase-table store (uploaded tables,
# and the cache of computed Mie tables). SHA-256 comes from formats::Sha256.
add_library(penumbra_store src/volume_store.cpp src/volume_file.cpp src/phase_table_store.cpp)
add_library(penumbra::store ALIAS penumbra_store)
target_include_directories(penumbra_store PUBLIC include)
target_link_libraries(penumbra_store PUBLIC penumbra::formats penumbra::mie PRIVATE
  penumbra::warnings nlohmann_json::nlohmann_json)

# Frame encoding (PNG, EXR, JPEG) in memory through OpenImageIO; the provenance text fields
# added to the encoded bytes by text_fields.cpp (CRC-32 from zlib).
add_library(penumbra_image src/frame.cpp src/text_fields.cpp)
add_library(penumbra::image ALIAS penumbra_image)
target_include_directories(penumbra_image PUBLIC include)
target_link_libraries(penumbra_image PUBLIC penumbra::protocol PRIVATE PkgConfig::OpenImageIO ZLIB::ZLIB penumbra::shared_math penumbra::warnings)

# Frame encoding (PNG, EXR, JPEG) in memory through OpenImageIO.
add_library(penumbra_image src/frame.cpp)
add_library(penumbra::image ALIAS penumbra_image)
target_include_directories(penumbra_image PUBLIC include)
target_link_libraries(penumbra_image PUBLIC penumbra::protocol PRIVATE PkgConfig::OpenImageIO penumbra::shared_math penumbra::warnings)

# Volumes in host memory, builtin volumes, and scenes resolved against their volume.
# Content hashes (SHA-256) come from OpenSSL's EVP API; NRRD and .nii.gz gzip from zlib;
# DICOM from GDCM, zipped DICOM series from libzip, OpenVDB through OpenImageIO's reader.
find_package(OpenSSL REQUIRED)
find_package(GDCM REQUIRED CONFIG)
pkg_check_modules(libzip REQUIRED IMPORTED_TARGET libzip)

add_library(penumbra_scene src/volume.cpp src/builtin_volumes.cpp src/frame_setup.cpp
  src/loaders.cpp src/nrrd.cpp src/downsample.cpp src/inflate.cpp src/nifti.cpp src/dicom.cpp
  src/dicom_check.cpp src/dicom_sources.cpp src/vdb.cpp src/detect.cpp)
add_library(penumbra::scene ALIAS penumbra_scene)
target_include_directories(penumbra_scene PUBLIC include)
target_link_libraries(penumbra_scene PUBLIC penumbra::protocol glm::glm PRIVATE penumbra::warnings penumbra::shared_math
  OpenSSL::Crypto ZLIB::ZLIB gdcmMSFF PkgConfig::libzip PkgConfig::OpenImageIO)
# GDCM's config names its headers' folder but exports no usage requirements for it.
target_include_directories(penumbra_scene SYSTEM PRIVATE ${GDCM_INCLUDE_DIRS})

# The volume store: files under the data directory with JSON headers.
target_sources(penumbra_scene PRIVATE src/volume_store.cpp src/volume_file.cpp)
target_link_libraries(penumbra_scene PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto)

# Phase tables for phase.model "mie": uploaded tables (stored like volumes) and computed ones.
target_sources(penumbra_scene PRIVATE src/phase_table_store.cpp src/phase_resolve.cpp)
target_link_libraries(penumbra_scene PUBLIC penumbra::mie)

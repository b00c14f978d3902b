# Volumes in host memory and the files they come from: NRRD, NIfTI, DICOM, OpenVDB and raw
# samples, detected from content, checked against the load limits, box-averaged when asked to;
# and the builtin procedural volumes. Content hashes (SHA-256) come from OpenSSL's EVP API;
# NRRD and .nii.gz gzip from zlib; DICOM from GDCM, zipped DICOM series from libzip, OpenVDB
# through OpenImageIO's reader. DICOM SEG colours (CIELab) go to sRGB through the Mie library's
# XYZ matrix, the one copy of it.
find_package(OpenSSL REQUIRED)
find_package(GDCM REQUIRED CONFIG)
pkg_check_modules(libzip REQUIRED IMPORTED_TARGET libzip)

add_library(penumbra_formats src/volume.cpp src/builtin_volumes.cpp src/loaders.cpp src/nrrd.cpp
  src/downsample.cpp src/inflate.cpp src/nifti.cpp src/dicom.cpp src/dicom_seg.cpp src/dicom_check.cpp
  src/dicom_sources.cpp src/vdb.cpp src/detect.cpp src/mapped_file.cpp src/sha256.cpp)
add_library(penumbra::formats ALIAS penumbra_formats)
target_include_directories(penumbra_formats PUBLIC include)
target_link_libraries(penumbra_formats PUBLIC penumbra::protocol glm::glm PRIVATE penumbra::warnings
  penumbra::shared_math penumbra::mie OpenSSL::Crypto ZLIB::ZLIB gdcmMSFF PkgConfig::libzip PkgConfig::OpenImageIO)
# GDCM's config names its headers' folder but exports no usage requirements for it.
target_include_directories(penumbra_formats SYSTEM PRIVATE ${GDCM_INCLUDE_DIRS})

# libFuzzer targets for Penumbra's parsers of untrusted input. A separate small CMake project
# (built by tests/fuzz/run.sh into build-fuzz/ with clang): it compiles just the parser sources
# it needs, so it needs no Vulkan, OpenImageIO, GDCM or libzip.
#   cmake -S tests/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ && cmake --build build-fuzz
cmake_minimum_required(VERSION 3.25)
project(penumbra_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: -DCMAKE_CXX_COMPILER=clang++")
endif()

find_package(nlohmann_json 3 REQUIRED)
find_package(OpenSSL REQUIRED)  # sha256.cpp: content_hash (SHA-256)
find_package(ZLIB REQUIRED)     # inflate.cpp, nrrd.cpp: gzip

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
set(SAN -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
        -fno-omit-frame-pointer)
# The parsers themselves are instrumented for coverage and sanitizers (fuzzer-no-link: the
# libFuzzer main comes in once, at the link of each target).
set(SAN_LIB -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
            -fno-omit-frame-pointer)

add_library(fuzz_protocol STATIC
  ${ROOT}/protocol/src/scene.cpp ${ROOT}/protocol/src/scene_json.cpp
  ${ROOT}/protocol/src/json_text.cpp ${ROOT}/protocol/src/api.cpp
  ${ROOT}/protocol/src/phase_table.cpp ${ROOT}/protocol/src/labels.cpp
  ${ROOT}/protocol/src/volume_meta.cpp)
target_include_directories(fuzz_protocol PUBLIC ${ROOT}/protocol/include)
target_link_libraries(fuzz_protocol PUBLIC nlohmann_json::nlohmann_json)
target_compile_options(fuzz_protocol PRIVATE ${SAN_LIB})

# The volume loaders without DICOM (GDCM), zip (libzip) and OpenVDB (OpenImageIO):
# fuzz_stubs.cpp answers those formats with an error, so load_volume_bytes (detect.cpp)
# dispatches for real to NRRD, NIfTI-1/2 (+gzip) and raw. dicom_check.cpp, the structural
# check that runs before GDCM sees a byte, has a target of its own.
add_library(fuzz_formats STATIC
  ${ROOT}/server/formats/src/loaders.cpp ${ROOT}/server/formats/src/nrrd.cpp
  ${ROOT}/server/formats/src/nifti.cpp ${ROOT}/server/formats/src/inflate.cpp
  ${ROOT}/server/formats/src/downsample.cpp ${ROOT}/server/formats/src/volume.cpp
  ${ROOT}/server/formats/src/detect.cpp ${ROOT}/server/formats/src/dicom_check.cpp
  ${ROOT}/server/formats/src/sha256.cpp
  fuzz_stubs.cpp)
target_include_directories(fuzz_formats PUBLIC ${ROOT}/server/formats/include ${ROOT}/server/formats/src)
target_link_libraries(fuzz_formats PUBLIC fuzz_protocol OpenSSL::Crypto ZLIB::ZLIB)
target_compile_options(fuzz_formats PRIVATE ${SAN_LIB})

foreach(target fuzz_scene_json fuzz_http_body fuzz_phase_table fuzz_volume_header fuzz_dicom_check)
  add_executable(${target} ${target}.cpp)
  target_compile_options(${target} PRIVATE ${SAN})
  target_link_options(${target} PRIVATE ${SAN})
endforeach()
target_link_libraries(fuzz_scene_json PRIVATE fuzz_protocol)
# The daemon's JSON body edge (server/http/src/json_body.h, header-only and without httplib).
target_link_libraries(fuzz_http_body PRIVATE fuzz_protocol)
target_include_directories(fuzz_http_body PRIVATE ${ROOT}/server/http/src)
target_link_libraries(fuzz_phase_table PRIVATE fuzz_protocol)
target_link_libraries(fuzz_volume_header PRIVATE fuzz_formats)
target_link_libraries(fuzz_dicom_check PRIVATE fuzz_formats)

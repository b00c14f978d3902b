cmake_minimum_required(VERSION 3.25)
project(penumbra VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(PENUMBRA_BUILD_TESTS "Build the test suite and benchmarks" ON)
# AddressSanitizer + UndefinedBehaviorSanitizer (gcc's runtimes) on every target of the project,
# compile and link; any UB report aborts. tests/sanitizers/run.sh builds build-asan/ with it.
# float-cast-overflow (a float out of an integer's range, or NaN, converted to it) is UB that
# gcc's -fsanitize=undefined leaves out.
option(PENUMBRA_SANITIZE "Build everything with -fsanitize=address,undefined" OFF)
if(PENUMBRA_SANITIZE)
  set(penumbra_sanitize_flags -fsanitize=address,undefined,float-cast-overflow
      -fno-omit-frame-pointer -fno-sanitize-recover=undefined,float-cast-overflow)
  add_compile_options(${penumbra_sanitize_flags})
  add_link_options(${penumbra_sanitize_flags})
endif()

# Warnings live on an INTERFACE target so that every module opts in the same way.
add_library(penumbra_warnings INTERFACE)
add_library(penumbra::warnings ALIAS penumbra_warnings)
target_compile_options(penumbra_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers)

find_package(nlohmann_json 3 REQUIRED)
find_package(glm REQUIRED)
find_package(Vulkan REQUIRED)
# Debian's OpenImageIOConfig.cmake names /usr/include/opencv4 even without OpenCV installed;
# the pkg-config file is accurate and needs nothing more.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OpenImageIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(Threads REQUIRED)
# zlib: gzip for NRRD and .nii.gz (server/scene), CRC-32 for PNG text chunks (server/image).
find_package(ZLIB REQUIRED)

include(cmake/embed_spirv.cmake)

add_subdirectory(shaders)
add_subdirectory(protocol)
add_subdirectory(server)
add_subdirectory(clients)

if(PENUMBRA_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

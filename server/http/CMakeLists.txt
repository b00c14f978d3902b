# HTTP routes and status codes (cpp-httplib), and the penumbrad daemon.
pkg_check_modules(httplib REQUIRED IMPORTED_TARGET cpp-httplib)
add_library(penumbra_http src/server.cpp src/routes_volumes.cpp src/routes_render.cpp src/routes_phase.cpp
  src/openapi.cpp)
add_library(penumbra::http ALIAS penumbra_http)
target_include_directories(penumbra_http PUBLIC include)
target_link_libraries(penumbra_http PUBLIC penumbra::service
  PRIVATE PkgConfig::httplib nlohmann_json::nlohmann_json penumbra::shared_math penumbra::warnings)

add_executable(penumbrad ../daemon/main.cpp)
target_link_libraries(penumbrad PRIVATE penumbra::http penumbra::service penumbra::warnings)
set_target_properties(penumbrad PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

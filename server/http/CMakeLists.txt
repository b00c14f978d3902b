# HTTP routes and status codes (cpp-httplib), and the penumbrad daemon.
pkg_check_modules(httplib REQUIRED IMPORTED_TARGET cpp-httplib)
add_library(penumbra_http src/server.cpp src/routes_volumes.cpp src/routes_render.cpp src/routes_phase.cpp
  src/routes_static.cpp src/openapi.cpp src/connections.cpp src/uploads.cpp)
add_library(penumbra::http ALIAS penumbra_http)
target_include_directories(penumbra_http PUBLIC include)
target_link_libraries(penumbra_http PUBLIC penumbra::service
  PRIVATE PkgConfig::httplib nlohmann_json::nlohmann_json penumbra::shared_math penumbra::warnings)

add_executable(penumbrad ../daemon/main.cpp)
target_link_libraries(penumbrad PRIVATE penumbra::http penumbra::service penumbra::warnings)
set_target_properties(penumbrad PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The browser client (clients/web, plain files, no build step) served at `/`: --web-root's
# default is the source tree's copy, and the installed copy where the source tree is gone
# (an image that keeps only `cmake --install` output).
include(GNUInstallDirs)
set(PENUMBRA_WEB_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/penumbra/web)
target_compile_definitions(penumbrad PRIVATE
  PENUMBRA_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/clients/web"
  PENUMBRA_INSTALLED_WEB_ROOT="${CMAKE_INSTALL_FULL_DATADIR}/penumbra/web")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/clients/web/ DESTINATION ${PENUMBRA_WEB_INSTALL_DIR})

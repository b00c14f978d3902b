include(GoogleTest)

# penumbra_test(name LABEL label SOURCES ... LIBS ...): one executable per test file, linked
# only with what it tests. Unit tests need no GPU; gpu tests run on the Vulkan device (lavapipe
# here) with the validation layer on, and any validation message fails them.
function(penumbra_test name)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main penumbra::warnings)
  target_compile_definitions(${name} PRIVATE PENUMBRA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(PENUMBRA_SANITIZE)
    # Under the sanitizers a test program's own source compiles at -O0: instrumented gtest,
    # httplib and JSON templates at -O1 are 40% of that build. The code under test keeps -O1.
    target_compile_options(${name} PRIVATE -O0)
  endif()
  if(PENUMBRA_SANITIZE AND ARG_LABEL STREQUAL "unit")
    # Under the sanitizers (tests/sanitizers/run.sh) a unit-test program runs once, all its tests
    # in one process: a process that loads OpenImageIO's ~260 libraries takes ~1 s to start under
    # ASan, which, once per test, would be most of the run.
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS ${ARG_LABEL})
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS ${ARG_LABEL} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

penumbra_test(test_protocol LABEL unit SOURCES unit/test_protocol.cpp LIBS penumbra::protocol)
penumbra_test(test_scene_errors LABEL unit SOURCES unit/test_scene_errors.cpp LIBS penumbra::protocol)
penumbra_test(test_scene_json_features LABEL unit SOURCES unit/test_scene_json_features.cpp
  LIBS penumbra::protocol)
penumbra_test(test_api LABEL unit SOURCES unit/test_api.cpp LIBS penumbra::protocol)
penumbra_test(test_phase LABEL unit SOURCES unit/test_phase.cpp LIBS penumbra::shared_math)
penumbra_test(test_volumes LABEL unit SOURCES unit/test_volumes.cpp LIBS penumbra::scene)
penumbra_test(test_frame_setup LABEL unit SOURCES unit/test_frame_setup.cpp LIBS penumbra::scene penumbra::shared_math)
penumbra_test(test_label_maps LABEL unit SOURCES unit/test_labels.cpp LIBS penumbra::scene)
penumbra_test(test_series LABEL unit SOURCES unit/test_series.cpp LIBS penumbra::protocol)
penumbra_test(test_phase_tables LABEL unit SOURCES unit/test_phase_tables.cpp LIBS penumbra::scene)
# With OpenImageIO itself, to count its interned strings, and the private text_fields.h.
penumbra_test(test_image LABEL unit SOURCES unit/test_image.cpp
  LIBS penumbra::image PkgConfig::OpenImageIO)
target_include_directories(test_image PRIVATE ${PROJECT_SOURCE_DIR}/server/image/src)
if(PENUMBRA_SANITIZE)
  # OpenImageIO leaks a string on a truncated PNG (tests/sanitizers/lsan.supp); the slow unwinder
  # sees through the libraries without frame pointers to the frame the suppression names.
  set_tests_properties(test_image PROPERTIES
    ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=string_append::fast_unwind_on_malloc=0")
endif()
penumbra_test(test_reference LABEL unit SOURCES unit/test_reference.cpp
  LIBS penumbra::reference penumbra::shared_math)
penumbra_test(test_path_tracer LABEL unit SOURCES unit/test_path_tracer.cpp
  LIBS penumbra::reference penumbra::protocol penumbra::shared_math)
penumbra_test(test_diffusion LABEL unit SOURCES unit/test_diffusion.cpp
  LIBS penumbra::diffusion penumbra::reference penumbra::protocol)
penumbra_test(test_slicing LABEL unit SOURCES unit/test_slicing.cpp LIBS penumbra::render)
# The renderer's private CPU-side tables (server/render/src): pure C++, tested without a device.
penumbra_test(test_tf_tables LABEL unit SOURCES unit/test_tf_tables.cpp LIBS penumbra::render)
target_include_directories(test_tf_tables PRIVATE ${PROJECT_SOURCE_DIR}/server/render/src)
penumbra_test(test_error_estimate LABEL unit SOURCES unit/test_error_estimate.cpp LIBS penumbra::render)
target_include_directories(test_error_estimate PRIVATE ${PROJECT_SOURCE_DIR}/server/render/src)
penumbra_test(test_loaders LABEL unit SOURCES unit/test_loaders.cpp LIBS penumbra::scene)
penumbra_test(test_formats LABEL unit SOURCES unit/test_formats.cpp
  LIBS penumbra::scene nlohmann_json::nlohmann_json)
penumbra_test(test_formats_hostile LABEL unit SOURCES unit/test_formats_hostile.cpp
  LIBS penumbra::scene)
penumbra_test(test_formats_render LABEL gpu SOURCES gpu/test_formats_render.cpp
  LIBS penumbra::render penumbra::reference penumbra::scene)
penumbra_test(test_volume_store LABEL unit SOURCES unit/test_volume_store.cpp LIBS penumbra::scene)
penumbra_test(test_volume_copies LABEL unit SOURCES unit/test_volume_copies.cpp LIBS penumbra::scene)
penumbra_test(test_mie LABEL unit SOURCES unit/test_mie.cpp LIBS penumbra::mie)
penumbra_test(test_phase_table LABEL unit SOURCES unit/test_phase_table.cpp
  LIBS penumbra::mie penumbra::protocol penumbra::shared_math)
penumbra_test(test_slicer LABEL gpu SOURCES gpu/test_slicer.cpp
  LIBS penumbra::render penumbra::reference)
penumbra_test(test_acceleration LABEL gpu SOURCES gpu/test_acceleration.cpp
  LIBS penumbra::render penumbra::reference)
penumbra_test(test_mie_render LABEL gpu SOURCES gpu/test_mie_render.cpp
  LIBS penumbra::render penumbra::reference penumbra::image)
penumbra_test(test_hard_cases LABEL gpu SOURCES gpu/test_hard_cases.cpp LIBS penumbra::render penumbra::reference penumbra::image)
penumbra_test(test_closed_forms LABEL gpu SOURCES gpu/test_closed_forms.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_clipping LABEL gpu SOURCES gpu/test_clipping.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_chromatic LABEL gpu SOURCES gpu/test_chromatic.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_multiple_scattering LABEL gpu SOURCES gpu/test_multiple_scattering.cpp
  LIBS penumbra::render penumbra::reference penumbra::image)
penumbra_test(test_lights LABEL gpu SOURCES gpu/test_lights.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_point_lights LABEL gpu SOURCES gpu/test_point_lights.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_surface_term LABEL gpu SOURCES gpu/test_surface_term.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::scene penumbra::shared_math)
penumbra_test(test_estimate LABEL gpu SOURCES gpu/test_estimate.cpp LIBS penumbra::render penumbra::reference penumbra::image)
penumbra_test(test_dense_media LABEL gpu SOURCES gpu/test_dense_media.cpp LIBS penumbra::render penumbra::reference penumbra::image penumbra::shared_math)
penumbra_test(test_cli LABEL gpu SOURCES gpu/test_cli.cpp
  LIBS penumbra::render penumbra::image penumbra::protocol)
target_compile_definitions(test_cli PRIVATE PENUMBRA_CLI="$<TARGET_FILE:penumbra>")
add_dependencies(test_cli penumbra)
pkg_check_modules(httplib_client REQUIRED IMPORTED_TARGET cpp-httplib)
# penumbra_http_test(name SOURCES ... [LIBS ...]): a test against a real penumbrad
# (tests/support/daemon_process.h starts it from PENUMBRAD), labelled http, with the client's
# libraries.
function(penumbra_http_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  penumbra_test(${name} LABEL http SOURCES ${ARG_SOURCES}
    LIBS ${ARG_LIBS} penumbra::image penumbra::protocol PkgConfig::httplib_client
    nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE PENUMBRAD="$<TARGET_FILE:penumbrad>")
  add_dependencies(${name} penumbrad)
endfunction()
penumbra_http_test(test_daemon SOURCES http/test_daemon.cpp)
target_compile_definitions(test_daemon PRIVATE PENUMBRA_CLI="$<TARGET_FILE:penumbra>")
add_dependencies(test_daemon penumbra)
penumbra_http_test(test_phase_http SOURCES http/test_phase_http.cpp)
penumbra_http_test(test_scene_features SOURCES http/test_scene_features.cpp)
penumbra_http_test(test_labels_http SOURCES http/test_labels_http.cpp)
penumbra_http_test(test_series_http SOURCES http/test_series_http.cpp)
penumbra_http_test(test_uploads_http SOURCES http/test_uploads_http.cpp)
penumbra_http_test(test_volume_copies_http SOURCES http/test_volume_copies_http.cpp)
# Accuracy over HTTP (issue 15): frames of a real penumbrad at max_error 0.01 against ground
# truth computed in the test for the same scene and volume (the CPU reference, a closed form).
# Labelled http, so tests/sanitizers/run.sh runs it too (about 18 s there: the reference takes
# fewer rays under the sanitizers), for the daemon's planner and estimate under ASan and UBSan.
penumbra_http_test(test_accuracy SOURCES http/test_accuracy.cpp
  LIBS penumbra::reference penumbra::scene penumbra::shared_math)
# The browser client's files at / (server/http/src/routes_static.cpp).
penumbra_http_test(test_static SOURCES http/test_static.cpp)

# The browser client end to end (tests/browser): a real penumbrad and Debian's headless
# Chromium, driven by playwright-core (deploy/setup.sh installs both). Screenshots go to
# browser-artifacts/ in the build folder.
find_program(PENUMBRA_NODE node)
if(PENUMBRA_NODE)
  add_test(NAME browser_client
    COMMAND ${PENUMBRA_NODE} --test --test-reporter=spec ${PROJECT_SOURCE_DIR}/tests/browser/browser.test.mjs
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests/browser)
else()
  add_test(NAME browser_client COMMAND sh -c "echo 'node not found: run deploy/setup.sh'; exit 1")
endif()
set_tests_properties(browser_client PROPERTIES LABELS browser TIMEOUT 600
  ENVIRONMENT "PENUMBRAD=$<TARGET_FILE:penumbrad>;PENUMBRA_WEB_ROOT=${PROJECT_SOURCE_DIR}/clients/web;PENUMBRA_BROWSER_ARTIFACTS=${PROJECT_BINARY_DIR}/browser-artifacts")

add_subdirectory(bench)

# Volumes held as tiles (issue 17): the tiled renderer against the one-image one, and the
# planner of tiles.
penumbra_test(test_volume_tiles LABEL gpu SOURCES gpu/test_volume_tiles.cpp LIBS penumbra::render)
penumbra_test(test_labels LABEL gpu SOURCES gpu/test_labels.cpp LIBS penumbra::render
  penumbra::reference)
penumbra_test(test_tile_layout LABEL unit SOURCES unit/test_tile_layout.cpp LIBS penumbra::render)
target_include_directories(test_tile_layout PRIVATE ${PROJECT_SOURCE_DIR}/server/render/src)

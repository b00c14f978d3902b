# Benchmarks print their figures (median of several frames, error against the CPU reference,
# ratios against a baseline measured in the same run). They are programs, not timed tests.
add_executable(bench_slicer bench_slicer.cpp)
target_link_libraries(bench_slicer PRIVATE penumbra::render penumbra::reference penumbra::warnings)

pkg_check_modules(httplib_bench REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(bench_daemon bench_daemon.cpp)
target_link_libraries(bench_daemon PRIVATE penumbra::render penumbra::image PkgConfig::httplib_bench
  nlohmann_json::nlohmann_json penumbra::warnings)
target_compile_definitions(bench_daemon PRIVATE PENUMBRAD="$<TARGET_FILE:penumbrad>")
add_dependencies(bench_daemon penumbrad)

# The speed-against-error report (issue 4): tests/bench/report/run.sh builds and runs this, then
# make_report.py writes REPORT.md and frontier.png.
add_executable(bench_frontier bench_frontier.cpp frontier_scenes.cpp frontier_configs.cpp)
target_link_libraries(bench_frontier PRIVATE penumbra::render penumbra::reference penumbra::image
  penumbra::scene penumbra::shared_math nlohmann_json::nlohmann_json penumbra::warnings)
target_compile_definitions(bench_frontier PRIVATE PENUMBRA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_mie bench_mie.cpp)
target_link_libraries(bench_mie PRIVATE penumbra::mie penumbra::warnings)

# Multiple scattering (issue 18): the single-scattering frame against the path-traced ground
# truth, and the ground truth's cost.
add_executable(bench_multiple_scattering bench_multiple_scattering.cpp)
target_link_libraries(bench_multiple_scattering PRIVATE penumbra::render penumbra::reference
  nlohmann_json::nlohmann_json penumbra::warnings)

# Label maps (issue 17): the label pick's cost per frame against the same cloud without labels,
# and the error of both against the CPU reference.
add_executable(bench_labels bench_labels.cpp)
target_link_libraries(bench_labels PRIVATE penumbra::render penumbra::reference penumbra::warnings)

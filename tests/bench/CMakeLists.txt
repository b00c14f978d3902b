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

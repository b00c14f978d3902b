# Benchmarks print their figures (median of several frames, error against the CPU reference,
# ratios against a baseline measured in the same run). They are programs, not timed tests.
add_executable(bench_slicer bench_slicer.cpp)
target_link_libraries(bench_slicer PRIVATE penumbra::render penumbra::reference penumbra::warnings)

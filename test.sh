#!/usr/bin/env bash
# Builds Penumbra and runs the whole test suite (unit tests, GPU tests on lavapipe with the
# Vulkan validation layer on). Usage: ./test.sh
set -euo pipefail
cd "$(dirname "$0")"
./deploy/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)"
export PENUMBRA_VALIDATION=1
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 900

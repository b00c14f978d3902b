#!/usr/bin/env bash
# Builds Penumbra and runs the whole test suite: ctest (unit tests, GPU tests on lavapipe with
# the Vulkan validation layer on, HTTP tests against a real daemon, the browser client in
# headless Chromium), the unit and HTTP tests again under the sanitizers, the fuzzers, the
# reliability suite and the deployment tests. Usage: ./test.sh
set -euo pipefail
cd "$(dirname "$0")"
./deploy/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)"
export PENUMBRA_VALIDATION=1
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 900

# --- Sanitizers (tests/sanitizers/): the unit and HTTP tests, and the daemon and CLI they start,
# built with AddressSanitizer, LeakSanitizer and UndefinedBehaviorSanitizer into build-asan/.
tests/sanitizers/run.sh

# --- Fuzzing (tests/fuzz/): the libFuzzer targets (clang, ASan + UBSan) built into build-fuzz/,
# 30 s each on a copy of the seed corpus, and the inputs that once crashed replayed.
tests/fuzz/run.sh 30

# --- Reliability (tests/reliability/): real daemons under overload, faults (kill -9 during
# uploads and renders, a full disk, slow and vanishing clients, deadlines) and bad input
# (tokens, CORS, traversal, overflowing sizes, oversized requests); every check asserts the
# status, the message and that what was stored is unchanged. It prints the figures it measured.
/usr/bin/python3 tests/reliability/suite.py build

# --- Deployment (tests/deploy/): the Kubernetes manifests offline; three replicas on one shared
# store behind nginx, under load, one killed; the container image built with podman, run, and a
# frame rendered through its port (the base image needs Debian's mirror the first time).
deploy_passed=0
t=$SECONDS; /usr/bin/python3 tests/deploy/k8s_check.py && deploy_passed=$((deploy_passed + 1))
echo "deploy: k8s manifests checked in $((SECONDS - t)) s"
t=$SECONDS; tests/deploy/replicas_test.sh build && deploy_passed=$((deploy_passed + 1))
echo "deploy: replicas test took $((SECONDS - t)) s"
t=$SECONDS; tests/deploy/container_test.sh && deploy_passed=$((deploy_passed + 1))
echo "deploy: container test took $((SECONDS - t)) s"
echo "deploy: $deploy_passed passed, $((3 - deploy_passed)) failed"
[ "$deploy_passed" = 3 ]

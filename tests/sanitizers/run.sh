#!/usr/bin/env bash
# The unit and HTTP tests (CTest labels unit and http) under AddressSanitizer, LeakSanitizer and
# UndefinedBehaviorSanitizer: configures build-asan/ with -DPENUMBRA_SANITIZE=ON (gcc, -O1 -g1),
# builds only the executables those tests need (the unit and http test programs, penumbrad and
# penumbra, which the HTTP tests launch) and runs them. Any sanitizer report, in a test program
# or in a daemon or CLI it starts (the children inherit the options below), fails its test.
# Leaks are suppressed only inside third-party libraries (tests/sanitizers/lsan.supp).
# The tests run with lavapipe's Vulkan driver preloaded (SANITIZE_PRELOAD, below).
# Usage: tests/sanitizers/run.sh   Environment: SANITIZE_BUILD_DIR (default build-asan),
# SANITIZE_JOBS (build and ctest, default 2), SANITIZE_REGEX (ctest -R, to run some tests),
# SANITIZE_PRELOAD (the libraries the tests run with preloaded; default lavapipe's, "" for none),
# SANITIZE_CXX_FLAGS (when build-asan/ is configured; default "-O1 -g1 -DNDEBUG": -O0 compiles a
# third faster but the Mie tests then run ten times slower, and the step takes longer).
set -uo pipefail
cd "$(dirname "$0")/../.."
build=${SANITIZE_BUILD_DIR:-build-asan}
jobs=${SANITIZE_JOBS:-2}
nice=(nice -n 19)

# The options every sanitized process gets, set before the build too: gtest_discover_tests runs
# each test program at build time to list its tests. halt_on_error/exitcode: the first report
# ends the process with a non-zero status; print_stacktrace: UBSan reports where.
export ASAN_OPTIONS=halt_on_error=1:abort_on_error=0:exitcode=86:detect_leaks=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=1:print_summary=1
export LSAN_OPTIONS=suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0:exitcode=86
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:print_summary=1:exitcode=86
export ASAN_SYMBOLIZER_PATH=${ASAN_SYMBOLIZER_PATH:-$(command -v llvm-symbolizer || true)}
# The Vulkan validation layer is a third-party library the GPU tests already run under; here it
# would only slow the daemon down and report its own allocations.
unset PENUMBRA_VALIDATION

# The test programs labelled unit or http in tests/CMakeLists.txt (penumbra_http_test() declares
# the HTTP ones), and what the HTTP tests run.
targets=$(grep -oP 'penumbra_test\(\K\w+(?= LABEL (unit|http)\b)' tests/CMakeLists.txt)
targets="$targets $(grep -oP '^penumbra_http_test\(\K\w+' tests/CMakeLists.txt)"
targets="$targets penumbrad penumbra"
[[ $targets == *test_daemon* ]] || {
  echo "sanitizers: found no HTTP test programs in tests/CMakeLists.txt" >&2
  exit 1
}

start=$SECONDS
mkdir -p "$build"
if [ ! -f "$build/CMakeCache.txt" ]; then
  # Ninja builds the test programs side by side (make builds the goals one after another);
  # -g1 (line tables: file:line in every report) compiles in about half the time of -g.
  generator=()
  command -v ninja >/dev/null && generator=(-G Ninja)
  "${nice[@]}" cmake -S . -B "$build" "${generator[@]}" -DPENUMBRA_SANITIZE=ON \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="${SANITIZE_CXX_FLAGS:--O1 -g1 -DNDEBUG}" \
    >"$build/configure.log" 2>&1 || {
    cat "$build/configure.log" >&2
    echo "sanitizers: configure failed" >&2
    exit 1
  }
fi
# shellcheck disable=SC2086
"${nice[@]}" cmake --build "$build" -j"$jobs" --target $targets >"$build/build.log" 2>&1 || {
  grep -E "error|Error" "$build/build.log" | head -30 >&2
  echo "sanitizers: build failed; log $build/build.log" >&2
  exit 1
}
built=$((SECONDS - start))
echo "sanitizers: built in $built s"

# The Vulkan driver stays loaded in every test process and what it starts. The Vulkan loader
# dlclose()s the driver in vkDestroyInstance; memory that only the driver's globals point to then
# looks leaked at exit, from "<unknown module>" frames no suppression can name. Mesa 22.3's
# lavapipe keeps such a block for the life of the process: util_cpu_detect() (once, at
# vkEnumeratePhysicalDevices) on AMD Zen CPUs realloc()s a 128-byte L3 affinity mask into the
# global util_cpu_caps and never frees it, so penumbrad and the CLI each "leaked" 128 bytes on
# Zen hosts (not on Intel ones). Preloaded, the driver is never unmapped: the block is reachable,
# no report. The preloaded library comes before the ASan runtime in the link order, so ASan's
# check of that order is off (verify_asan_link_order=0; the driver defines no function ASan
# intercepts). Set for ctest only: the build's gtest_discover_tests runs without it.
if [ -z "${SANITIZE_PRELOAD+set}" ]; then
  SANITIZE_PRELOAD=
  for icd in /usr/share/vulkan/icd.d/lvp_icd.*.json /etc/vulkan/icd.d/lvp_icd.*.json; do
    [ -f "$icd" ] || continue
    lib=$(sed -n 's/.*"library_path": *"\([^"]*\)".*/\1/p' "$icd")
    [ -f "$lib" ] && SANITIZE_PRELOAD="$lib" && break
  done
fi
ctest_env=()
if [ -n "$SANITIZE_PRELOAD" ]; then
  ctest_env=(env "LD_PRELOAD=$SANITIZE_PRELOAD${LD_PRELOAD:+ $LD_PRELOAD}"
    "ASAN_OPTIONS=$ASAN_OPTIONS:verify_asan_link_order=0")
fi

t=$SECONDS
ctest_args=(--test-dir "$build" -L 'unit|http' --output-on-failure -j"$jobs" --timeout 900)
[ -n "${SANITIZE_REGEX:-}" ] && ctest_args+=(-R "$SANITIZE_REGEX")
"${nice[@]}" "${ctest_env[@]}" ctest "${ctest_args[@]}" >"$build/ctest.log" 2>&1
rc=$?
tail -n 30 "$build/ctest.log" | sed -n '/tests passed\|tests failed\|The following tests\|^\s*[0-9]* - /p'
if [ $rc -ne 0 ]; then
  # The output of each failed test (ctest --output-on-failure put it after the test's line).
  awk '/\*\*\*(Failed|Exception|Timeout)|Failed  +[0-9.]+ sec/ {on = 1; print; next}
       /^ *Start +[0-9]+:|^ *[0-9]+\/[0-9]+ Test +#/ {on = 0} on' "$build/ctest.log" | head -n 400 >&2
  grep -E "(ERROR: (Address|Leak)Sanitizer|runtime error:|SUMMARY: )" "$build/ctest.log" | sort | uniq -c | head -20 >&2
  echo "sanitizers: FAILED; log $build/ctest.log" >&2
fi
echo "sanitizers: tests took $((SECONDS - t)) s (build $built s, total $((SECONDS - start)) s)"
exit $rc

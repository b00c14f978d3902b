#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/CMakeLists.txt, clang, ASan + UBSan) into build-fuzz/
# and runs each for a bounded time on a copy of its seed corpus; then replays every input in
# tests/fuzz/regressions/<target>/ (inputs that once crashed). Exits non-zero on any crash,
# leak, sanitizer report or timeout, keeping the input under build-fuzz/crashes/<target>/.
# Usage: tests/fuzz/run.sh [seconds_per_target]   (default 30; 0: replay only, no fuzzing)
# Environment: FUZZ_TARGETS="fuzz_scene_json ..." to run some; FUZZ_JOBS (build, default 2);
# FUZZ_BUILD_DIR (default build-fuzz).
set -uo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-30}
targets=${FUZZ_TARGETS:-"fuzz_scene_json fuzz_http_body fuzz_phase_table fuzz_volume_header fuzz_dicom_check"}
build=${FUZZ_BUILD_DIR:-build-fuzz}
nice=(nice -n 19)

start=$SECONDS
if ! command -v clang++ >/dev/null; then
  echo "fuzz: clang++ not found (deploy/setup.sh installs clang and libclang-rt-14-dev)" >&2
  exit 1
fi
if [ ! -f "$build/CMakeCache.txt" ]; then
  "${nice[@]}" cmake -S tests/fuzz -B "$build" -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null || exit 1
fi
"${nice[@]}" cmake --build "$build" -j"${FUZZ_JOBS:-2}" >/dev/null || {
  echo "fuzz: build failed; rerun: cmake --build $build" >&2
  exit 1
}
echo "fuzz: built in $((SECONDS - start)) s"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export ASAN_SYMBOLIZER_PATH=${ASAN_SYMBOLIZER_PATH:-$(command -v llvm-symbolizer || true)}
flags=(-rss_limit_mb=2048 -timeout=10 -max_len=8192 -print_final_stats=1)
failed=0
for target in $targets; do
  crashes="$PWD/$build/crashes/$target"
  work="$build/work/$target"
  log="$build/logs/$target.log"
  mkdir -p "$crashes" "$build/logs"
  dict=()
  dict_file=tests/fuzz/$target.dict
  [ "$target" = fuzz_http_body ] && dict_file=tests/fuzz/fuzz_scene_json.dict  # scene bodies
  [ -f "$dict_file" ] && dict=(-dict="$dict_file")

  # Inputs that once crashed: each must now pass.
  regressions=(tests/fuzz/regressions/"$target"/*)
  if [ -e "${regressions[0]}" ]; then
    if ! "${nice[@]}" "$build/$target" "${flags[@]}" "${regressions[@]}" >"$log.regressions" 2>&1; then
      echo "fuzz: $target: a regression input fails again; see $log.regressions" >&2
      grep -E "^(==[0-9]+==ERROR|SUMMARY|.*invariant broken|Running: )" "$log.regressions" | tail -5 >&2
      failed=1
      continue
    fi
    echo "fuzz: $target: ${#regressions[@]} regression inputs pass"
  fi
  [ "$seconds" -gt 0 ] || continue

  # A fresh copy of the committed corpus: what the run finds stays under build-fuzz/work/.
  rm -rf "$work" && mkdir -p "$work" && cp tests/fuzz/corpus/"$target"/* "$work"/
  t=$SECONDS
  "${nice[@]}" "$build/$target" "${flags[@]}" "${dict[@]}" -max_total_time="$seconds" \
    -artifact_prefix="$crashes/" "$work" >"$log" 2>&1
  rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  echo "fuzz: $target: ${runs:-?} executions in $((SECONDS - t)) s (corpus ${work}: $(ls "$work" | wc -l) inputs)"
  if [ $rc -ne 0 ]; then
    failed=1
    echo "fuzz: $target FAILED (exit $rc); log $log" >&2
    grep -E "^(==[0-9]+==ERROR|SUMMARY|.*invariant broken)" "$log" | head -5 >&2
    for f in $(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log"); do
      echo "fuzz: crash input kept: $f  (reproduce: $build/$target $f)" >&2
    done
  fi
done
echo "fuzz: done in $((SECONDS - start)) s"
exit $failed

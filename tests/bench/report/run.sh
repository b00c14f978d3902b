#!/bin/bash
# The one command behind tests/bench/report/REPORT.md and frontier.png (issue 4):
#   tests/bench/report/run.sh            full run (~15 minutes on a 2-core lavapipe machine),
#                                        rewrites the committed REPORT.md and frontier.png
#   tests/bench/report/run.sh --quick    smoke run (tens of seconds); report in the output folder
# Environment: BUILD_DIR (default build; configured as Release if absent), OUT_DIR (default
# $BUILD_DIR/bench-report, or bench-report-quick), JOBS (default 2), and BENCH_ARGS passed on to
# bench_frontier (e.g. BENCH_ARGS="--scenes demo_cloud,box --frames 7").
# CPU reference frames are cached in the output folder by scene hash: a second run only times.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
build_dir=${BUILD_DIR:-build}
case $build_dir in /*) ;; *) build_dir=$root/$build_dir ;; esac

quick=0
for arg in "$@"; do
  case $arg in
    --quick) quick=1 ;;
    *) echo "usage: $0 [--quick]" >&2; exit 2 ;;
  esac
done

if [ "$quick" = 1 ]; then
  out_dir=${OUT_DIR:-$build_dir/bench-report-quick}
  report_dir=$out_dir
  mode=--quick
else
  out_dir=${OUT_DIR:-$build_dir/bench-report}
  report_dir=$here
  mode=
fi

if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build_dir" -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build_dir" -j"${JOBS:-2}" --target bench_frontier bench_multiple_scattering

mkdir -p "$out_dir"
# shellcheck disable=SC2086  # BENCH_ARGS is a list of arguments on purpose
"$build_dir/tests/bench/bench_frontier" --out "$out_dir" $mode ${BENCH_ARGS:-} |
  tee "$out_dir/bench_frontier.log"

# Multiple scattering (issue 18): single scattering against the path tracer on a thick cloud.
ms_args=()
[ "$quick" = 1 ] && ms_args=(--size 32 --side 32 --samples 64 --frames 1)
"$build_dir/tests/bench/bench_multiple_scattering" "${ms_args[@]}" \
  --json "$out_dir/multiple_scattering.json" | tee "$out_dir/bench_multiple_scattering.log"

command="tests/bench/report/run.sh${mode:+ $mode}"
/usr/bin/python3 "$here/make_report.py" --results "$out_dir/results.json" \
  --multiple-scattering "$out_dir/multiple_scattering.json" \
  --markdown "$report_dir/REPORT.md" --plot "$report_dir/frontier.png" --command "$command"
echo "report: $report_dir/REPORT.md, $report_dir/frontier.png"

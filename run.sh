#!/usr/bin/env bash
# Builds Penumbra and starts the daemon on http://127.0.0.1:8080/ with the built-in demo cloud
# stored (its id is printed). Ctrl-C stops it cleanly. Usage: ./run.sh [extra penumbrad flags]
set -euo pipefail
cd "$(dirname "$0")"
./deploy/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)" --target penumbrad penumbra
exec ./build/penumbrad --demo 1 --data-dir "${PENUMBRA_DATA_DIR:-penumbra-data}" "$@"

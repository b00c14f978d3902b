#!/usr/bin/env bash
# Builds Penumbra and renders the built-in demo cloud to demo.png (the daemon arrives with the
# HTTP service; until then the CLI is the way in). Usage: ./run.sh [OUTPUT.png]
set -euo pipefail
cd "$(dirname "$0")"
./deploy/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build build -j"$(nproc)" --target penumbra
out="${1:-demo.png}"
./build/penumbra render -o "$out" --stats
echo "wrote $out"

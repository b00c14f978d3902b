#!/usr/bin/env bash
# Installs everything Penumbra needs to build, run and test on Debian bookworm. Idempotent:
# packages already present are not fetched again. Run as root (or with sudo available).
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  ninja-build  # tests/sanitizers/run.sh builds its test programs in parallel with it
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools glslang-tools
  libopenimageio-dev openimageio-tools
  nlohmann-json3-dev libcpp-httplib-dev libglm-dev libssl-dev zlib1g-dev
  libgtest-dev googletest
  # volume formats: DICOM through GDCM, the real MRI/DICOM test files and the tools that read them
  libgdcm-dev python3-nibabel python3-pydicom python3-numpy
  # the speed-against-error report's plot
  python3-matplotlib
  libzip-dev python3-openvdb  # zipped DICOM series (libzip); writing test .vdb files (pyopenvdb)
  # the browser client's end-to-end tests: Debian's Chromium driven by playwright-core (npm);
  # npm only where no npm is installed (NodeSource's nodejs ships its own and conflicts with it)
  chromium nodejs $(command -v npm >/dev/null || echo npm)
  clang libclang-rt-14-dev llvm  # fuzzing (tests/fuzz/): clang++, libFuzzer and sanitizer runtimes, llvm-symbolizer
  podman runc netavark iptables debootstrap nginx wrk curl python3-yaml python3-kubernetes  # deploy tests: image build (podman, debootstrap), replicas behind nginx, load test, k8s manifest check
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]})); then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present"
fi

# The browser tests' npm packages (tests/browser/package-lock.json), when missing or older than
# the lock file.
browser=tests/browser
cd "$(dirname "$0")/.."
if [ ! -d "$browser/node_modules" ] || [ "$browser/package-lock.json" -nt "$browser/node_modules" ]; then
  echo "setup: npm ci in $browser"
  (cd "$browser" && npm ci --no-audit --no-fund --loglevel=error >/dev/null && touch node_modules)
fi

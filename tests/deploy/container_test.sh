#!/usr/bin/env bash
# The container image, end to end: makes the base with debootstrap (skipped when podman
# already holds it), builds deploy/Containerfile with podman, runs the image with a port
# published on loopback, waits for its health check, renders a frame through the port and
# checks the PNG (signature, size, decoded pixels not blank), uploads a volume and renders
# it by id, then stops and removes the container. Prints the timings and the image size.
#
#   tests/deploy/container_test.sh        # env: PENUMBRA_IMAGE (localhost/penumbra:latest),
#                                         # PENUMBRA_BASE_IMAGE, KEEP_CONTAINER=1
# Needs root, podman, runc, debootstrap (deploy/setup.sh) and the network to Debian's mirror.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
py=/usr/bin/python3
export PYTHONDONTWRITEBYTECODE=1  # importing clients/loadtest leaves no __pycache__ in the tree
image="${PENUMBRA_IMAGE:-localhost/penumbra:latest}"
base="${PENUMBRA_BASE_IMAGE:-localhost/penumbra-base:bookworm}"
# DESIGN.md section 3: podman with runc, and bounded ulimits on build and run.
podman=(podman --runtime runc)
limits=(--ulimit nofile=1024:1024 --ulimit nproc=1024:1024)
t0=$(date +%s)
name="penumbra-test-$$"
work="$(mktemp -d /tmp/penumbra-container.XXXXXX)"
cleanup() {
  if [ "${KEEP_CONTAINER:-0}" != 1 ]; then "${podman[@]}" rm -f -v -t 5 "$name" > /dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
fail() {
  echo "container_test: FAIL: $*"
  "${podman[@]}" logs --tail 20 "$name" 2>&1 | sed 's/^/  container: /' || true
  exit 1
}

# The whole body first, then grep: `curl | grep -q` fails under pipefail when grep exits at the
# first match and curl, still writing, gets SIGPIPE ("curl: (23) Failed writing body").
body_has() {  # URL, then grep's options and pattern
  local body
  body=$(curl -fsS "$1") || return 1
  shift
  grep -q "$@" <<< "$body"
}

# 1. The base image (debootstrap, once) and the image.
t=$(date +%s)
"$root/deploy/base-image.sh" "$base"
base_s=$(($(date +%s) - t))
t=$(date +%s)
"${podman[@]}" build "${limits[@]}" --format docker --build-arg BASE="$base" \
  -f "$root/deploy/Containerfile" -t "$image" "$root" > "$work/build.log" 2>&1 ||
  { tail -n 40 "$work/build.log"; fail "podman build"; }
build_s=$(($(date +%s) - t))
grep "runtime packages:" "$work/build.log" | tail -n 1 | sed 's/^/container_test: /'
size="$("${podman[@]}" image inspect --format '{{.Size}}' "$image")"
echo "container_test: built $image in ${build_s} s (base ${base_s} s), $((size / 1000000)) MB"

# What went into the image: no compiler, no -dev package, a non-root user.
"${podman[@]}" run --rm "${limits[@]}" --health-cmd none --entrypoint /bin/bash "$image" -c \
  'set -e; ! command -v c++ && ! command -v cmake && test -z "$(dpkg -l | awk "/^ii/ && \$2 ~ /-dev(:|$)/")" && test "$(id -u)" = 10001 && test -x /usr/local/bin/penumbra' \
  > /dev/null || fail "the image holds build tools or -dev packages, or runs as root"

# 2. Run it, published on a loopback port.
port="$($py -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
t=$(date +%s)
# (Without systemd podman cannot schedule the HEALTHCHECK's timer and says so on stderr: noise,
# kept in podman.log; the check itself is run by hand below.)
"${podman[@]}" run -d --name "$name" "${limits[@]}" -p "127.0.0.1:$port:8080" "$image" \
  > /dev/null 2>> "$work/podman.log" || { cat "$work/podman.log"; fail "podman run"; }
url="http://127.0.0.1:$port"
for _ in $(seq 1 120); do
  curl -fsS -o /dev/null "$url/healthz" 2> /dev/null && break
  sleep 0.5
done
curl -fsS -o /dev/null "$url/healthz" || fail "no answer on $url/healthz"
echo "container_test: healthy on $url after $(($(date +%s) - t)) s"
# The image's own HEALTHCHECK (docker format keeps it) runs and passes.
healthcheck="$("${podman[@]}" image inspect --format '{{.HealthCheck.Test}}' "$image")" ||
  fail "podman image inspect"
case "$healthcheck" in *healthz*) ;; *) fail "the image has no HEALTHCHECK on /healthz ($healthcheck)" ;; esac
"${podman[@]}" healthcheck run "$name" > /dev/null 2>> "$work/podman.log" || fail "the image's HEALTHCHECK fails"
body_has "$url/readyz" ready || fail "/readyz"
curl -fsS "$url/v1/device" > "$work/device.json" || fail "/v1/device"
echo "container_test: device $($py -c "import json; print(json.load(open('$work/device.json'))['device'])")"

# 3. A frame through the published port: PNG signature, dimensions, and not blank.
check_png() {  # file width height
  $py - "$1" "$2" "$3" "$root/clients/loadtest" << 'EOF'
import sys
sys.path.insert(0, sys.argv[4])
from penumbra_load import check_png, png_pixels
data = open(sys.argv[1], "rb").read()
w, h = int(sys.argv[2]), int(sys.argv[3])
problem = check_png(data, w, h)
if problem:
    sys.exit("container_test: FAIL: " + problem)
_, _, channels, rows = png_pixels(data)
pixels = [row[i:i + channels] for row in rows for i in range(0, len(row), channels)]
alpha = [p[3] for p in pixels] if channels == 4 else [255]
lit = sum(1 for p in pixels if max(p[:3]) > 8)
if len(set(pixels)) < 16 or max(alpha) < 32 or lit < len(pixels) // 50:
    sys.exit("container_test: FAIL: the frame is blank (%d distinct pixels, max alpha %d, %d lit)"
             % (len(set(pixels)), max(alpha), lit))
print("container_test: frame %dx%d PNG, %d distinct pixels, %d%% lit, max alpha %d" % (
    w, h, len(set(pixels)), 100 * lit // len(pixels), max(alpha)))
EOF
}
curl -fsS -o "$work/cloud.png" -D "$work/cloud.headers" -X POST "$url/v1/render" \
  -d '{"volume": {"builtin": "cloud", "size": 64}, "image": {"width": 160, "height": 120},
       "light": {"intensity": 2.5, "ambient": 0.2}}' || fail "POST /v1/render"
grep -qi '^content-type: image/png' "$work/cloud.headers" || fail "the frame is not image/png"
check_png "$work/cloud.png" 160 120 || fail "the builtin cloud's frame"

# An upload into the container's data volume, rendered by its id.
$py -c 'import sys; n = 32; sys.stdout.buffer.write(bytes(max(0, 255 - 12 * int(((x - 16) ** 2 + (y - 16) ** 2 + (z - 16) ** 2) ** 0.5)) for z in range(n) for y in range(n) for x in range(n)))' > "$work/ball.raw"
vid="$(curl -fsS -X POST "$url/v1/volumes?dims=32,32,32&dtype=uint8" -H 'Content-Type: application/octet-stream' \
  --data-binary @"$work/ball.raw" | $py -c 'import json, sys; print(json.load(sys.stdin)["id"])')" ||
  fail "POST /v1/volumes"
curl -fsS -o "$work/ball.png" -X POST "$url/v1/render" -H "X-Penumbra-Volume: $vid" \
  -d "{\"volume\": {\"id\": \"$vid\"}, \"image\": {\"width\": 96, \"height\": 96},
       \"transfer_function\": {\"points\": [{\"value\": 0, \"opacity\": 0}, {\"value\": 255, \"opacity\": 0.4}]}}" ||
  fail "render of the uploaded volume"
check_png "$work/ball.png" 96 96 || fail "the uploaded volume's frame"
stored=$("${podman[@]}" exec "$name" ls /var/lib/penumbra/volumes) || fail "podman exec ls"
grep -q "$vid" <<< "$stored" || fail "the volume is not in the data volume"
body_has "$url/metrics" '^penumbra_frames_total' || fail "/metrics"
body_has "$url/" -i '<html' || fail "the browser client is not served at /"

# 4. Stop (SIGTERM drains) and remove.
t=$(date +%s)
"${podman[@]}" stop -t 30 "$name" > /dev/null 2>> "$work/podman.log" || fail "podman stop"
code="$("${podman[@]}" inspect --format '{{.State.ExitCode}}' "$name")"
[ "$code" = 0 ] || fail "penumbrad exited $code on SIGTERM"
"${podman[@]}" rm -v "$name" > /dev/null 2>> "$work/podman.log"
echo "container_test: stopped cleanly in $(($(date +%s) - t)) s"
echo "container_test: passed in $(($(date +%s) - t0)) s (base ${base_s} s, build ${build_s} s)"

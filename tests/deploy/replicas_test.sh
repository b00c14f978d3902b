#!/usr/bin/env bash
# Three penumbrad replicas on loopback, ONE shared data directory (--shared-data-dir 1),
# behind nginx with deploy/nginx.conf's routing (consistent hashing on X-Penumbra-Volume),
# driven by clients/loadtest/penumbra_load.py. Asserts:
#   1. a volume uploaded through one replica is found by the others (GET and render by id);
#   2. requests for one volume land on one replica (nginx's access log);
#   3. kill -9 of a replica under load loses no request: nginx sends the requests again to
#      another replica, which reads the volume from the shared store; every frame is valid
#      and the same request always gives the same frame;
#   4. the killed replica, restarted, finds what was stored while it was down.
# Prints the figures: requests, failures, p50/p99 before, during and after the kill.
#
#   tests/deploy/replicas_test.sh [BUILD_DIR]      # default: build (PENUMBRA_BUILD_DIR too)
#   env: LOAD_SECONDS (24), KILL_AT (8), CONCURRENCY (6), KEEP=1 keeps the work directory
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="$(cd "${1:-${PENUMBRA_BUILD_DIR:-$root/build}}" && pwd)"
py=/usr/bin/python3
export PYTHONDONTWRITEBYTECODE=1  # importing clients/loadtest leaves no __pycache__ in the tree
load_seconds="${LOAD_SECONDS:-24}"
kill_at="${KILL_AT:-8}"
concurrency="${CONCURRENCY:-6}"
t0=$(date +%s)

for tool in "$build/penumbrad" nginx curl "$py"; do
  command -v "$tool" > /dev/null || { echo "replicas_test: $tool missing (deploy/setup.sh)"; exit 1; }
done

work="$(mktemp -d /tmp/penumbra-replicas.XXXXXX)"
chmod 755 "$work"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2> /dev/null || true; done
  if [ "${KEEP:-0}" = 1 ]; then echo "replicas_test: work directory kept: $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
fail() {
  echo "replicas_test: FAIL: $*"
  for f in "$work"/replica*.log "$work"/nginx/error.log; do
    [ -f "$f" ] && { echo "--- $f (last lines)"; tail -n 15 "$f"; }
  done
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

# Four free loopback ports: nginx and three replicas.
read -r lb_port p1 p2 p3 < <($py -c '
import socket
socks = [socket.socket() for _ in range(4)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])
for s in socks: s.close()')
replica_ports=("$p1" "$p2" "$p3")
data="$work/data"

start_replica() {  # index (0..2)
  local i=$1
  "$build/penumbrad" --address 127.0.0.1 --port "${replica_ports[$i]}" --data-dir "$data" \
    --shared-data-dir 1 --threads 8 --queue-length 64 --host-cache-mib 256 \
    --device-budget-mib 512 --access-log 1 >> "$work/replica$i.out" 2>> "$work/replica$i.log" &
  replica_pid[$i]=$!
  pids+=("$!")
}
wait_healthy() {  # url
  for _ in $(seq 1 150); do
    curl -fsS -o /dev/null "$1/healthz" 2> /dev/null && return 0
    sleep 0.2
  done
  return 1
}

declare -a replica_pid
for i in 0 1 2; do start_replica "$i"; done
for i in 0 1 2; do
  wait_healthy "http://127.0.0.1:${replica_ports[$i]}" || fail "replica $i did not start"
done
echo "replicas_test: replicas on ports ${replica_ports[*]}, shared data dir $data"

# nginx: deploy/nginx.conf as it is, but for the replica and listen lines (between the
# BEGIN/END markers) and a prefix of its own.
mkdir -p "$work/nginx/logs" "$work/nginx/temp"
chmod 777 "$work/nginx/temp"  # nginx's workers (user nobody) write request bodies there
servers=""
for p in "${replica_ports[@]}"; do
  servers+="        server 127.0.0.1:$p max_fails=1 fail_timeout=10s;\n"
done
awk -v servers="$servers" -v listen="        listen 127.0.0.1:$lb_port;\n" '
  /# BEGIN replicas/ { print; printf "%s", servers; skip = 1; next }
  /# END replicas/   { skip = 0 }
  /# BEGIN listen/   { print; printf "%s", listen; skip = 1; next }
  /# END listen/     { skip = 0 }
  !skip' "$root/deploy/nginx.conf" > "$work/nginx/nginx.conf"
grep -q "server 127.0.0.1:$p3" "$work/nginx/nginx.conf" || fail "the nginx.conf markers are gone"
nginx -t -q -p "$work/nginx/" -c "$work/nginx/nginx.conf" -e stderr 2> "$work/nginx/error.log" ||
  fail "nginx -t rejects the generated configuration"
nginx -p "$work/nginx/" -c "$work/nginx/nginx.conf" -e stderr -g 'daemon off;' \
  2>> "$work/nginx/error.log" &
pids+=("$!")
lb="http://127.0.0.1:$lb_port"
for _ in $(seq 1 50); do curl -fsS -o /dev/null "$lb/nginx-healthz" 2> /dev/null && break; sleep 0.1; done
wait_healthy "$lb" || fail "nginx does not answer"
echo "replicas_test: nginx on port $lb_port"

# 1. One store: a volume uploaded through replica 0 is found by replicas 1 and 2 at once.
$py -c 'import sys; n = 20; sys.stdout.buffer.write(bytes((x * y + z) % 251 for z in range(n) for y in range(n) for x in range(n)))' > "$work/vol.raw"
up="$(curl -fsS -X POST "http://127.0.0.1:$p1/v1/volumes?dims=20,20,20&dtype=uint8" \
  -H 'Content-Type: application/octet-stream' --data-binary @"$work/vol.raw")" || fail "upload to replica 0"
vid="$(printf '%s' "$up" | $py -c 'import json, sys; print(json.load(sys.stdin)["id"])')"
curl -fsS -o /dev/null "http://127.0.0.1:$p2/v1/volumes/$vid" ||
  fail "replica 1 does not find volume $vid uploaded through replica 0"
curl -fsS -o "$work/frame.png" -X POST "http://127.0.0.1:$p3/v1/render" \
  -d "{\"volume\": {\"id\": \"$vid\"}, \"image\": {\"width\": 64, \"height\": 48}}" ||
  fail "replica 2 cannot render volume $vid uploaded through replica 0"
$py -c "
import sys; sys.path.insert(0, '$root/clients/loadtest')
from penumbra_load import check_png
problem = check_png(open('$work/frame.png', 'rb').read(), 64, 48)
sys.exit('replica 2 frame: ' + problem if problem else 0)" || fail "bad frame"
body_has "http://127.0.0.1:$p3/v1/volumes" "$vid" || fail "replica 2's list lacks $vid"
echo "replicas_test: ok: a volume uploaded through replica 0 is listed, described and rendered by the others"

# 2 and 3. The load, with replica K killed (kill -9) KILL_AT seconds in. K: the replica that
# serves the first seeded volume, so the kill hits requests in flight.
load_json="$work/load.json"
$py "$root/clients/loadtest/penumbra_load.py" --url "$lb" --duration "$load_seconds" \
  --concurrency "$concurrency" --volumes 6 --preview-size 64 --final-size 128 \
  --builtin-size 32 --upload-size 16 --timeout 60 \
  --metrics-url "http://127.0.0.1:$p1/metrics" --metrics-url "http://127.0.0.1:$p2/metrics" \
  --metrics-url "http://127.0.0.1:$p3/metrics" \
  --json "$load_json" --samples > "$work/load.txt" 2>&1 &
load_pid=$!
pids+=("$load_pid")
# Wait for the seed uploads and the first renders, then find the first volume's replica.
for _ in $(seq 1 100); do
  [ -s "$work/nginx/logs/access.log" ] && grep -q ' POST /v1/render 200 ' "$work/nginx/logs/access.log" && break
  sleep 0.1
done
sleep "$kill_at"
# (awk reads the log itself: no pipe for pipefail to trip on when it stops early)
read -r first_key victim_addr < <(awk '
  $2 == "POST" && $3 == "/v1/render" && $4 == 200 && $7 ~ /^key=[0-9a-f]+$/ {
    key = substr($7, 5); addr = substr($5, 10); sub(/,.*/, "", addr); print key, addr; exit
  }' "$work/nginx/logs/access.log")
victim=-1
for i in 0 1 2; do [ "127.0.0.1:${replica_ports[$i]}" = "$victim_addr" ] && victim=$i; done
[ "$victim" -ge 0 ] || fail "cannot tell which replica serves $first_key ($victim_addr)"
# A long frame of that volume, sent through nginx so that it is being rendered by the victim
# when it dies: nginx must send it again to another replica, which loads the volume from the
# shared store.
long_body="{\"volume\": {\"id\": \"$first_key\"}, \"image\": {\"width\": 192, \"height\": 192}, \"quality\": {\"slices\": 192, \"light_resolution\": 192}}"
curl -sS -o "$work/long.png" -w '%{http_code}' -X POST "$lb/v1/render" \
  -H "X-Penumbra-Volume: $first_key" -H 'X-Long-Frame: 1' -d "$long_body" > "$work/long.status" &
long_pid=$!
pids+=("$long_pid")
sleep 0.4
kill_epoch="$($py -c 'import time; print(time.time())')"
kill -9 "${replica_pid[$victim]}"
echo "replicas_test: killed replica $victim ($victim_addr, pid ${replica_pid[$victim]}) under load"
wait "$long_pid" || true
[ "$(cat "$work/long.status")" = 200 ] || fail "the frame in flight on the killed replica: HTTP $(cat "$work/long.status")"
$py -c "
import sys; sys.path.insert(0, '$root/clients/loadtest')
from penumbra_load import check_png
problem = check_png(open('$work/long.png', 'rb').read(), 192, 192)
sys.exit('the frame in flight: ' + problem if problem else 0)" || fail "bad frame"
echo "replicas_test: ok: the frame in flight on the killed replica was rendered by another"
load_rc=0
wait "$load_pid" || load_rc=$?
cat "$work/load.txt"

# 4. The killed replica comes back on the same store and finds what was stored meanwhile.
start_replica "$victim"
wait_healthy "http://127.0.0.1:${replica_ports[$victim]}" || fail "the restarted replica"
newest="$($py -c "
import json; r = json.load(open('$load_json')); print(r['volumes'][-1])")"
curl -fsS -o /dev/null "http://127.0.0.1:${replica_ports[$victim]}/v1/volumes/$newest" ||
  fail "the restarted replica does not find $newest"
echo "replicas_test: ok: the restarted replica finds the volumes stored while it was down"

# The figures and the assertions on them (routing from nginx's log, windows from the samples).
$py "$root/tests/deploy/replicas_report.py" "$load_json" "$work/nginx/logs/access.log" \
  "$kill_epoch" "$victim_addr" || fail "see above"
[ "$load_rc" = 0 ] || fail "the load test reported failures or wrong frames (exit $load_rc)"
echo "replicas_test: passed in $(($(date +%s) - t0)) s"

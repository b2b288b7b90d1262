#!/usr/bin/env bash
# Sets up camscroll, runs the daemon on a bundled recording (no camera needed) and watches its
# events. Usage: scripts/demo.sh [SECONDS]   (default 10; 0 runs until Ctrl-C)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-10}"
scripts/setup.sh
bin=target/release/camscroll
dir="$(mktemp -d)"
sock="$dir/camscroll.sock"

"$bin" run --replay fixtures/rectangle.y4m --realtime --loop --socket "$sock" &
daemon=$!
cleanup() {
  kill -TERM "$daemon" 2>/dev/null || true
  wait "$daemon" 2>/dev/null || true
  rmdir "$dir" 2>/dev/null || true
}
trap cleanup EXIT
trap "exit 130" INT TERM HUP PIPE

for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.1; done
echo "demo: the camera follows a rectangle (right, down, left, up) on fixtures/rectangle.y4m" >&2
if [ "$seconds" = "0" ]; then
  "$bin" watch --socket "$sock" --streams scroll,status
else
  timeout --signal=INT "$seconds" "$bin" watch --socket "$sock" --streams scroll,status || true
fi

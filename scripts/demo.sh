#!/usr/bin/env bash
# Sets up camscroll, runs the daemon on a bundled recording (no camera needed) and shows what
# it does: the page's position as the scroll stream moves it, a plot of the path, a summary and
# the commands to try next. The daemon's log goes to a file of its own.
# Usage: scripts/demo.sh [SECONDS]   (default 10; 0 runs until Ctrl-C)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-10}"
scripts/setup.sh
bin=target/release/camscroll
dir="$(mktemp -d)"
sock="$dir/camscroll.sock"
log="$dir/daemon.log"

# Scale 10: the recording's camera moves a few dozen pixels; the page moves ten times that.
"$bin" run --replay fixtures/rectangle.y4m --realtime --loop --socket "$sock" \
  --set scroll.scale_x=10 --set scroll.scale_y=10 2>"$log" &
daemon=$!
cleanup() {
  kill -TERM "$daemon" 2>/dev/null || true
  wait "$daemon" 2>/dev/null || true
  rm -f "$sock"
}
trap cleanup EXIT
trap "exit 130" INT TERM HUP PIPE

for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.1; done
[ -S "$sock" ] || { echo "demo: the daemon did not start:" >&2; cat "$log" >&2; exit 1; }
cat >&2 <<EOF
demo: camscroll run replays fixtures/rectangle.y4m: the camera moves right, down, left and up
      over a photograph, in a loop. The page follows it (scroll.scale 10 page pixels per pixel
      of motion): below, its position as the scroll stream (camscroll watch) adds it up.
      The daemon's log: $log
EOF

# The scroll lines (JSON) summed: a live line on a terminal, then a plot, the extent, a summary.
summarise() {
  awk -v live="$([ -t 2 ] && echo 1 || echo 0)" '
    function num(key,   m) {
      if (match($0, "\"" key "\":-?[0-9.eE+-]+")) return substr($0, RSTART + length(key) + 3, RLENGTH - length(key) - 3) + 0
      return 0
    }
    /"type":"scroll"/ {
      x += num("dx"); y += num("dy"); n++
      seq = num("seq"); if (first == "") first = seq
      if (x < minx) minx = x; if (x > maxx) maxx = x
      if (y < miny) miny = y; if (y > maxy) maxy = y
      px[n] = x; py[n] = y
      if (live && n % 5 == 0) printf "\r  page at x %7.0f px  y %7.0f px  (%d scroll events)", x, y, n > "/dev/stderr"
    }
    END {
      if (live) printf "\r\033[K" > "/dev/stderr"
      if (n == 0) { print "demo: no scroll events came"; exit }
      W = 60; H = 16; w = maxx - minx; h = maxy - miny; if (w < 1) w = 1; if (h < 1) h = 1
      for (r = 0; r < H; r++) for (c = 0; c < W; c++) grid[r, c] = " "
      for (i = 1; i <= n; i++) grid[int((py[i] - miny) / h * (H - 1)), int((px[i] - minx) / w * (W - 1))] = "*"
      grid[int((py[1] - miny) / h * (H - 1)), int((px[1] - minx) / w * (W - 1))] = "S"
      grid[int((py[n] - miny) / h * (H - 1)), int((px[n] - minx) / w * (W - 1))] = "E"
      printf "The page'"'"'s path (S start, E end; x right, y down), %.0f x %.0f page pixels:\n", w, h
      for (r = 0; r < H; r++) { line = "  |"; for (c = 0; c < W; c++) line = line grid[r, c]; print line "|" }
      printf "\nframes %d, scroll events %d, page moved x %.0f..%.0f px, y %.0f..%.0f px, now at (%.0f, %.0f)\n", seq - first + 1, n, minx, maxx, miny, maxy, x, y
    }'
}

if [ "$seconds" = "0" ]; then
  echo "demo: Ctrl-C ends it" >&2
  "$bin" --log warn watch --json --socket "$sock" --streams scroll,status | summarise || true
else
  timeout --signal=INT "$seconds" "$bin" --log warn watch --json --socket "$sock" --streams scroll,status | summarise || true
fi
cat <<EOF

Next:
  $bin view README.md --socket $sock     the text under the scroll stream (while this runs: scripts/demo.sh 0)
  $bin devices                            your cameras, and the mode camscroll would pick
  $bin run                                the daemon on /dev/video0, at \$XDG_RUNTIME_DIR/camscroll.sock
  $bin watch                              its events, from another terminal
  $bin run --uinput                       also a virtual wheel for every app (needs /dev/uinput; docs/natural-scrolling.md)
  $bin trial --simulate                   the paper's usability test with a simulated hand
EOF

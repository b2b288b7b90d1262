# The camera on demand on the kernel's vivid driver, run inside the VM (scripts/vm/run.sh) as
# root, with the host's root read-only at / and the output directory at /mnt. tests/vm/main.rs
# prepends B (the camscroll binary), K (the kernel's module tree), V (its version) and R (the
# repository), then checks what this leaves in /mnt. tests/vm/ondemand.py does the measuring:
# the daemon's descriptors of /dev/video0 (/proc/PID/fd), what its clients hear, and when.
set -u
step() { echo "== $*"; echo "$*" >> /mnt/steps; }
ctl() { v4l2-ctl -d /dev/video0 "$@"; }
wait_socket() {
  for _ in $(seq 100); do [ -S "$1" ] && return 0; sleep 0.1; done
  echo "no socket $1"; return 1
}
# The idle close is short (1 s) to keep the VM run short.
CLOSE=1
# measure NAME MODE [camscroll run options...]: a daemon on vivid, measured by ondemand.py.
measure() {
  local name=$1 mode=$2
  shift 2
  rm -f /tmp/cs.sock
  "$B" run --device /dev/video0 --socket /tmp/cs.sock --set source.width=320 \
    --set source.height=180 --set "source.idle_close_s=$CLOSE" "$@" 2> "/mnt/daemon-$name.log" &
  local daemon=$!
  wait_socket /tmp/cs.sock || return 1
  timeout 300 /usr/bin/python3 "$R/tests/vm/ondemand.py" "$mode" "$B" /tmp/cs.sock "$daemon" "$CLOSE" \
    > "/mnt/ondemand-$name.json" 2> "/mnt/ondemand-$name.err"
  echo "ondemand.py exit $?" >> "/mnt/ondemand-$name.err"
  kill -TERM "$daemon"; wait "$daemon"; echo "daemon exit $?" >> "/mnt/daemon-$name.log"
}

step load vivid
modprobe -d "$K" -S "$V" vivid n_devs=1 node_types=0x1 || exit 1
# A textured pattern (16x16 checkers) without OSD text, moving left: tracking and scrolling.
ctl -c test_pattern=10 -c osd_text_mode=2 -c horizontal_movement=1 -c vertical_movement=3

step subscriber
measure subscriber subscriber

step wheel
modprobe -d "$K" -S "$V" uinput || exit 1
modprobe -d "$K" -S "$V" evdev || exit 1
measure wheel wheel --uinput
step wheel-paused
measure wheel-paused wheel-paused --set output.uinput.enabled=true --set scroll.start_paused=true
step done

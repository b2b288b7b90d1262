# The libinput job, run inside the VM (scripts/vm/run.sh) as root, with the host's root
# read-only at / and the output directory at /mnt. tests/vm/libinput.rs prepends B (the camscroll
# binary), K, V (the kernel's modules and version), R (the checkout), T (the test binary, whose
# ignored test libinput::zoom_driver drives a zoom wheel), C (the clip) and Z (the zoom clip),
# then checks what this leaves in /mnt. udev initialises the nodes (libinput refuses a node udev has not seen).
set -u
step() { echo "== $*"; echo "$*" >> /mnt/steps; }
wait_for() {  # wait_for SECONDS FILE PATTERN
  for _ in $(seq $(($1 * 10))); do grep -q "$3" "$2" 2>/dev/null && return 0; sleep 0.1; done
  echo "waited $1 s for '$3' in $2"; return 1
}
wait_count() {  # wait_count SECONDS FILE PATTERN N: until N lines of FILE match PATTERN
  for _ in $(seq $(($1 * 10))); do
    [ "$(grep -c "$3" "$2" 2>/dev/null)" -ge "$4" ] && return 0; sleep 0.1
  done
  echo "waited $1 s for $4 lines '$3' in $2"; return 1
}
node_of() {  # node_of NAME: the /dev/input/event* node of the input device called NAME
  for ev in /sys/class/input/event*; do
    [ "$(cat "$ev/device/name" 2>/dev/null)" = "$1" ] && echo "/dev/input/$(basename "$ev")"
  done
}
udev_node() {  # udev_node NODE: wait until udev has initialised it (udevd saw it appear;
  # udevadm trigger and settle do nothing in a chroot)
  for _ in $(seq 300); do
    udevadm info --query=property "$1" 2>/dev/null | grep -q USEC_INITIALIZED && break
    sleep 0.1
  done
  udevadm info --query=property "$1"
}
ready_node() {  # ready_node NAME PREFIX: NAME's node, once udev has initialised it; recorded in
  # /mnt/PREFIX-node.txt and /mnt/PREFIX-udev.txt
  local n
  n=$(node_of "$1")
  echo "node $n" > "/mnt/$2-node.txt"
  [ -n "$n" ] || return 1
  udev_node "$n" > "/mnt/$2-udev.txt" 2>&1
  echo "$n"
}

step modules
modprobe -d "$K" -S "$V" uinput || exit 1
modprobe -d "$K" -S "$V" evdev || exit 1
step udev
# /run is a fresh tmpfs (scripts/vm/init); udevd keeps its database there.
/lib/systemd/systemd-udevd --daemon || exit 1
libinput --version > /mnt/libinput-version.txt

# Scroll: the daemon replays the clip in real time into the virtual wheel; libinput's events,
# the raw node's and the socket's scroll stream are recorded side by side. It starts paused (the
# replay closed) and is resumed once all three listen: the clip then plays from its start.
step scroll
"$B" run --uinput --replay "$C" --realtime --socket /tmp/cs.sock \
  --set scroll.start_paused=true 2> /mnt/li-daemon.log &
daemon=$!
for _ in $(seq 100); do [ -S /tmp/cs.sock ] && break; sleep 0.1; done
"$B" watch --json --socket /tmp/cs.sock --streams scroll,status > /mnt/li-scroll.jsonl 2> /mnt/li-watch.err &
watcher=$!
node=$(ready_node "camscroll wheel" li) || exit 1
timeout 300 /usr/bin/python3 "$R/tests/vm/wheel_events.py" "$node" /tmp/raw-ready > /mnt/li-raw.json 2> /mnt/li-raw.err &
reader=$!
stdbuf -oL libinput debug-events --device "$node" > /mnt/li-events.txt 2> /mnt/li-events.err &
li=$!
wait_for 60 /mnt/li-events.txt DEVICE_ADDED
for _ in $(seq 300); do [ -e /tmp/raw-ready ] && break; sleep 0.1; done
wait_for 60 /mnt/li-scroll.jsonl '"ack"'
step "listening; resume"
"$B" ctl --socket /tmp/cs.sock resume > /dev/null
wait_for 300 /mnt/li-scroll.jsonl '"state":"ended"'
step "clip ended"
# The wheel settles what libinput holds a moment after the motion rests.
sleep 2
kill -INT "$watcher"; wait "$watcher"
kill -INT "$li"; wait "$li"
kill -TERM "$daemon"; wait "$daemon"; echo "daemon exit $?" >> /mnt/li-daemon.log
wait "$reader"; echo "reader exit $?" >> /mnt/li-raw.err

# Zoom: the test binary's driver makes a wheel with zoom (Ctrl + wheel), scrolls, zooms in and
# out, then zooms until SIGTERM; libinput's events show Ctrl around the zoom notches only.
step zoom
CAMSCROLL_VM_ZOOM=/mnt "$T" --ignored --exact libinput::zoom_driver --nocapture \
  > /mnt/zoom-driver.log 2>&1 &
driver=$!
wait_for 60 /mnt/zoom-driver.log "node ready" || exit 1
znode=$(ready_node "camscroll zoom" zoom) || exit 1
stdbuf -oL libinput debug-events --show-keycodes --device "$znode" > /mnt/zoom-events.txt 2> /mnt/zoom-events.err &
zli=$!
wait_for 60 /mnt/zoom-events.txt DEVICE_ADDED
touch /tmp/zoom-go
wait_for 120 /mnt/zoom-driver.log "zooming until SIGTERM" || exit 1
sleep 1.5
kill -TERM "$driver"; wait "$driver"; echo "driver exit $?" >> /mnt/zoom-driver.log
sleep 1
kill -INT "$zli"; wait "$zli"

# Zoom through the daemon: it replays Z (a zoom recording: in and out, looped) with the zoom
# gesture and the wheel's Ctrl + wheel on, and is stopped by SIGTERM while zooming in again.
step daemon-zoom
"$B" run --uinput --replay "$Z" --realtime --loop --socket /tmp/cz.sock \
  --set scroll.start_paused=true --set zoom.enabled=true --set output.uinput.zoom=true \
  2> /mnt/dz-daemon.log &
dz=$!
for _ in $(seq 100); do [ -S /tmp/cz.sock ] && break; sleep 0.1; done
"$B" watch --json --socket /tmp/cz.sock --streams zoom,scroll,status > /mnt/dz-stream.jsonl 2> /mnt/dz-watch.err &
dzw=$!
dznode=$(ready_node "camscroll wheel" dz) || exit 1
stdbuf -oL libinput debug-events --show-keycodes --device "$dznode" > /mnt/dz-events.txt 2> /mnt/dz-events.err &
dzli=$!
wait_for 60 /mnt/dz-events.txt DEVICE_ADDED
wait_for 60 /mnt/dz-stream.jsonl '"ack"'
"$B" ctl --socket /tmp/cz.sock resume > /dev/null
# Zoomed in and out once; then 3 steps into the next zoom in.
wait_count 300 /mnt/dz-stream.jsonl '"factor":0\.' 6 || exit 1
n=$(grep -c '"factor":1\.' /mnt/dz-stream.jsonl)
wait_count 120 /mnt/dz-stream.jsonl '"factor":1\.' $((n + 3)) || exit 1
step "zooming in; SIGTERM"
kill -TERM "$dz"; wait "$dz"; echo "daemon exit $?" >> /mnt/dz-daemon.log
sleep 1
kill -INT "$dzw" 2>/dev/null; wait "$dzw"  # it may have ended with the daemon's socket
kill -INT "$dzli"; wait "$dzli"
step done

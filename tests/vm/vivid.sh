# The real-driver job, run inside the VM (scripts/vm/run.sh) as root, with the host's root
# read-only at / and the output directory at /mnt. tests/it/vm.rs prepends B (the camscroll
# binary), K (the kernel's module tree) and V (its version), then checks what this leaves in /mnt.
set -u
step() { echo "== $*"; echo "$*" >> /mnt/steps; }
ctl() { v4l2-ctl -d /dev/video0 "$@"; }
pattern() {
  # A textured pattern (16x16 checkers), no OSD text over it, no movement.
  ctl -c test_pattern=10 -c osd_text_mode=2 -c horizontal_movement=3 -c vertical_movement=3
}
wait_socket() {
  for _ in $(seq 100); do [ -S "$1" ] && return 0; sleep 0.1; done
  echo "no socket $1"; return 1
}
watch_for() {  # watch_for SECONDS FILE: the scroll, motion and status streams for a while
  timeout -s INT "$1" "$B" watch --json --socket /tmp/cs.sock --streams scroll,motion,status > "$2" 2>/dev/null
}

step load vivid
modprobe -d "$K" -S "$V" vivid n_devs=1 || exit 1
ls -l /dev/video* /dev/v4l/by-path 2>&1
step devices
"$B" devices > /mnt/devices.txt 2> /mnt/devices.err
echo "devices exit $?" >> /mnt/devices.txt
# With a config that prefers another format, the pick follows it.
"$B" devices --set 'source.formats=["nv12","gray"]' > /mnt/devices-nv12.txt 2>&1
# A wider tracking width picks a larger mode; a configured size is taken as it is.
"$B" devices --set tracker.max_width=640 --set tracker.detect_level=2 > /mnt/devices-640.txt 2>&1
"$B" devices --set source.width=1280 --set source.height=720 > /mnt/devices-720p.txt 2>&1
# A size vivid does not list: it grants its nearest, which is what is used.
step "odd size"
"$B" record --device /dev/video0 --set source.width=333 --set source.height=250 \
  --output /tmp/odd.y4m --frames 3 > /dev/null 2> /mnt/record-odd.err
echo "exit $?" >> /mnt/record-odd.err
head -c 60 /tmp/odd.y4m | head -n 1 > /mnt/record-odd.header
pattern

# Directions, for the format camscroll picks (GREY) and two it is told to take, each in the
# mode chosen by cost (no size given: 320x180, the smallest ≥ tracker.max_width = 320).
for fmt in default yuyv nv12; do
  step "format $fmt"
  set_fmt=()
  [ "$fmt" = default ] || set_fmt=(--set "source.formats=[\"$fmt\"]")
  "$B" run --device /dev/video0 --socket /tmp/cs.sock "${set_fmt[@]}" 2> "/mnt/daemon-$fmt.log" &
  daemon=$!
  wait_socket /tmp/cs.sock || exit 1
  "$B" ctl --socket /tmp/cs.sock status > "/mnt/status-$fmt.json"
  "$B" ctl --socket /tmp/cs.sock get source > "/mnt/get-source-$fmt.json"
  for phase in none:3:3 left:1:3 right:5:3 up:3:1 down:3:5; do
    IFS=: read -r name h v <<< "$phase"
    ctl -c horizontal_movement="$h" -c vertical_movement="$v"
    sleep 0.7
    watch_for 2.5 "/mnt/$fmt-$name.jsonl"
  done
  pattern
  kill -TERM "$daemon"; wait "$daemon"; echo "daemon exit $?" >> "/mnt/daemon-$fmt.log"
done

# Hot-plug: unbind the driver while the daemon streams (what unplugging a USB camera does; rmmod
# is refused while the node is open), then bind it again.
step hotplug
# By a stable name, as udev would make it (the VM has no udev): looked up in /dev/v4l/by-id.
mkdir -p /dev/v4l/by-id
ln -sf ../../video0 /dev/v4l/by-id/vivid-test-video-index0
"$B" run --device vivid-test-video-index0 --socket /tmp/cs.sock --set source.width=320 \
  --set source.height=180 2> /mnt/daemon-hotplug.log &
daemon=$!
wait_socket /tmp/cs.sock || exit 1
timeout -s INT 14 "$B" watch --json --socket /tmp/cs.sock --streams scroll,status > /mnt/hotplug.jsonl 2>/dev/null &
watcher=$!
ctl -c horizontal_movement=1
sleep 2
# Unloading the module is what the issue asks; the kernel refuses it while a node is open (the
# open file holds the module), so the same departure is made by unbinding the device.
if rmmod vivid 2> /mnt/rmmod.err; then
  step "unloaded vivid"
  sleep 3
  modprobe -d "$K" -S "$V" vivid n_devs=1
  step "reloaded vivid"
else
  dev=$(basename "$(readlink -f /sys/class/video4linux/video0/device)")
  echo "$dev" > /sys/bus/platform/drivers/vivid/unbind
  step "unbound $dev"
  sleep 3
  echo "$dev" > /sys/bus/platform/drivers/vivid/bind
  step "bound $dev"
fi
for _ in $(seq 50); do [ -e /dev/video0 ] && break; sleep 0.1; done
pattern
ctl -c horizontal_movement=1
wait "$watcher"
"$B" ctl --socket /tmp/cs.sock status > /mnt/status-hotplug.json
kill -TERM "$daemon"; wait "$daemon"; echo "daemon exit $?" >> /mnt/daemon-hotplug.log

# A busy device: another program streams from it.
step busy
pattern
v4l2-ctl -d /dev/video0 --stream-mmap --stream-count=100000 > /dev/null 2>&1 &
streamer=$!
sleep 1
"$B" run --device /dev/video0 --socket /tmp/busy.sock > /dev/null 2> /mnt/busy.err
echo "exit $?" >> /mnt/busy.err
kill "$streamer"; wait "$streamer" 2>/dev/null

# Record what the camera shows, then replay the recording.
step record
ctl -c horizontal_movement=5 -c vertical_movement=1
"$B" record --device /dev/video0 --set source.width=320 --set source.height=180 \
  --output /tmp/rec.y4m --frames 60 > /mnt/record.jsonl 2> /mnt/record.err
echo "exit $?" >> /mnt/record.err
"$B" replay /tmp/rec.y4m > /mnt/replay.jsonl 2> /mnt/replay.err
echo "exit $?" >> /mnt/replay.err
pattern

# The virtual scroll wheel: what the daemon emits comes out of /dev/input/eventN, added up.
step uinput
# evdev makes the /dev/input/event* nodes (a module in Debian's kernel).
modprobe -d "$K" -S "$V" uinput || exit 1
modprobe -d "$K" -S "$V" evdev || exit 1
ls -l /dev/uinput
# Not writable for this user: refused, naming the udev rule.
setpriv --reuid=65534 --regid=65534 --clear-groups "$B" run --uinput --device /dev/video0 \
  --socket /tmp/nobody.sock > /dev/null 2> /mnt/uinput-denied.err
echo "exit $?" >> /mnt/uinput-denied.err
pattern
"$B" run --uinput --device /dev/video0 --socket /tmp/cs.sock --set source.width=320 \
  --set source.height=180 --set scroll.start_paused=true 2> /mnt/daemon-uinput.log &
daemon=$!
wait_socket /tmp/cs.sock || exit 1
node=""
for ev in /sys/class/input/event*; do
  [ "$(cat "$ev/device/name" 2>/dev/null)" = "camscroll wheel" ] && node=/dev/input/$(basename "$ev")
done
echo "node $node" > /mnt/uinput-node.txt
[ -n "$node" ] || exit 1
timeout 60 /usr/bin/python3 "$R/tests/vm/wheel_events.py" "$node" /tmp/reader-ready > /mnt/wheel.json 2> /mnt/wheel.err &
reader=$!
for _ in $(seq 100); do [ -e /tmp/reader-ready ] && break; sleep 0.1; done
timeout -s INT 12 "$B" watch --json --socket /tmp/cs.sock --streams scroll,status > /mnt/uinput-scroll.jsonl 2>/dev/null &
watcher=$!
for _ in $(seq 100); do [ -s /mnt/uinput-scroll.jsonl ] && break; sleep 0.1; done
"$B" ctl --socket /tmp/cs.sock resume > /dev/null
ctl -c horizontal_movement=1 -c vertical_movement=3
sleep 3
ctl -c horizontal_movement=3 -c vertical_movement=1
sleep 3
"$B" ctl --socket /tmp/cs.sock pause > /dev/null
pattern
wait "$watcher"
kill -TERM "$daemon"; wait "$daemon"; echo "daemon exit $?" >> /mnt/daemon-uinput.log
wait "$reader"; echo "reader exit $?" >> /mnt/wheel.err
step done

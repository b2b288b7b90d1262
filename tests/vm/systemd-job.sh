# Runs under real systemd in the VM: the shipped units, socket activation, readiness, a client
# receiving events from vivid, stop. Leaves its findings in /mnt for tests/vm/main.rs.
set -u
step() { echo "== $*"; echo "$*" >> /mnt/sd-steps; }
# Waits up to a minute for a command to succeed (a unit to reach a state under emulation,
# where a loaded host can make start-up take seconds).
wait_for() {
  local i
  for i in $(seq 60); do
    "$@" >/dev/null 2>&1 && return 0
    sleep 1
  done
  return 1
}
tracking() { systemctl show "$@" -p StatusText | grep -q 'StatusText=tracking'; }
step modprobe
modprobe vivid n_devs=1 node_types=0x1 || exit 1
# udev would give the node to group video (the VM has no udev).
chgrp video /dev/video0 && chmod 0660 /dev/video0
v4l2-ctl -d /dev/video0 -c test_pattern=10 -c osd_text_mode=2 -c horizontal_movement=1 -c vertical_movement=3
step socket
systemctl start camscroll.socket
systemctl show camscroll.service -p ActiveState > /mnt/sd-before.txt
stat -c '%a %G %F' /run/camscroll.sock > /mnt/sd-socket.txt
step activation
# The first client starts the service (socket activation).
timeout -s INT 30 camscroll watch --json --socket /run/camscroll.sock --streams scroll,status > /mnt/sd-watch.jsonl 2> /mnt/sd-watch.err &
watcher=$!
wait_for tracking camscroll.service
sleep 2
systemctl show camscroll.service -p ActiveState -p SubState -p StatusText -p NRestarts -p Type > /mnt/sd-show.txt
journalctl -b -u camscroll.service --no-pager > /mnt/sd-journal-early.txt 2>&1
timeout 20 camscroll ctl --socket /run/camscroll.sock status > /mnt/sd-ctl-status.json 2>&1
wait "$watcher"
step reload
systemctl reload camscroll.service
sleep 1
systemctl show camscroll.service -p ActiveState -p SubState > /mnt/sd-reload.txt
step stop
systemctl stop camscroll.service camscroll.socket
systemctl show camscroll.service -p ActiveState -p Result > /mnt/sd-stopped.txt
if [ -e /run/camscroll.sock ]; then echo present; else echo gone; fi > /mnt/sd-after.txt
step start
# Started directly: the socket comes with it (Requires=), READY=1 ends the start job.
systemctl start camscroll.service
systemctl show camscroll.service -p ActiveState -p SubState > /mnt/sd-started.txt
timeout 20 camscroll ctl --socket /run/camscroll.sock status > /mnt/sd-started-status.json 2>&1
systemctl stop camscroll.service camscroll.socket
if [ -e /run/camscroll.sock ]; then echo present; else echo gone; fi > /mnt/sd-after2.txt
step uinput
# The virtual wheel from the hardened service, with the shipped drop-in (installed by setup).
modprobe uinput && modprobe evdev || exit 1
# What the udev rule 70-camscroll-uinput.rules does (the VM has no udev).
chgrp camscroll /dev/uinput && chmod 0660 /dev/uinput
sed -i '/^\[output.uinput\]/,/^\[/ s/^enabled = false/enabled = true/' /etc/camscroll/camscroll.toml
systemctl start camscroll.service
sleep 3
systemctl show camscroll.service -p ActiveState -p SubState > /mnt/sd-uinput.txt
cat /sys/class/input/*/name > /mnt/sd-uinput-devices.txt 2>&1
systemctl stop camscroll.service camscroll.socket
# verbose: the fields camscroll logs to the journal (tracing-journald) are shown too
journalctl -b -u camscroll.service -u camscroll.socket --no-pager -o verbose > /mnt/sd-journal.txt 2>&1
step done

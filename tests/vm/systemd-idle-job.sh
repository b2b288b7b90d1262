# Runs under real systemd in the VM (set up by tests/vm/systemd-setup.sh, which runs it as
# /mnt/systemd-job.sh): the shipped socket-activated units with a short idle exit. Each round a
# client connects (systemd starts the daemon), receives events from vivid and leaves; the
# daemon closes the camera after source.idle_close_s and exits after server.idle_exit_s, the
# socket listening on; the next round's connection starts it again. Leaves its findings in /mnt
# for tests/vm/main.rs.
set -u
step() { echo "== $*"; echo "$*" >> /mnt/sd-steps; }
now() { date +%s.%N; }
since() { echo "$(now) $1" | awk '{printf "%.2f", $1 - $2}'; }
# How many descriptors of process $1 point at /dev/video*, or "gone".
video_fds() {
  [ -d "/proc/$1/fd" ] || { echo gone; return; }
  find "/proc/$1/fd" -lname '/dev/video*' 2>/dev/null | wc -l
}
show() { systemctl show "$@" | tr '\n' ' '; echo; }

step modprobe
modprobe vivid n_devs=1 node_types=0x1 || exit 1
# udev would give the node to group video (the VM has no udev).
chgrp video /dev/video0 && chmod 0660 /dev/video0
v4l2-ctl -d /dev/video0 -c test_pattern=10 -c osd_text_mode=2 -c horizontal_movement=1 -c vertical_movement=3

step drop-in
# The shipped ExecStart= line, with a 3 s idle exit instead of 60 s and a 1 s idle close.
shipped=$(grep '^ExecStart=' /etc/systemd/system/camscroll.service)
echo "$shipped" > /mnt/sd-idle-shipped.txt
mkdir -p /etc/systemd/system/camscroll.service.d
{
  echo "[Service]"
  echo "ExecStart="
  echo "$shipped" | sed 's/server.idle_exit_s=60/server.idle_exit_s=3/; s/$/ --set source.idle_close_s=1/'
} > /etc/systemd/system/camscroll.service.d/idle.conf
# Under emulation on a loaded host a reload can outlast systemctl's D-Bus timeout (seen:
# "Reload daemon failed: Connection timed out"): try again.
for i in 1 2 3; do systemctl daemon-reload && break; sleep 5; done
systemctl show camscroll.service -p ExecStart > /mnt/sd-idle-execstart.txt
systemctl start camscroll.socket
show camscroll.service -p ActiveState > /mnt/sd-idle-before.txt

# The binary and its libraries read once, so that the first client does not spend its time
# loading them over 9p.
camscroll --version > /dev/null

# Rounds 1 and 2: a client subscribed to scroll, motion and status, until it got 20 scrolls;
# round 3: `ctl status` only. After each, until the unit is inactive: when the daemon's
# descriptors of /dev/video* went (while it ran), when it exited, when the unit was inactive,
# in seconds after the client left.
for round in 1 2 3; do
  step "round $round"
  out=/mnt/sd-idle-watch$round.jsonl
  if [ "$round" -lt 3 ]; then
    timeout -s INT 60 camscroll watch --json --socket /run/camscroll.sock --streams scroll,motion,status \
      > "$out" 2> "/mnt/sd-idle-watch$round.err" &
    client=$!
    for _ in $(seq 600); do
      [ "$(grep -c '"type":"scroll"' "$out")" -ge 20 ] && break
      sleep 0.1
    done
    pid=$(systemctl show camscroll.service -p MainPID --value)
    { show camscroll.service -p ActiveState -p SubState -p MainPID; echo "video_fds=$(video_fds "$pid")"; } \
      > "/mnt/sd-idle-during$round.txt"
    kill -INT "$client"; wait "$client"
    t0=$(now)
  else
    # A client that only asks: systemd starts the daemon for it too.
    timeout 60 camscroll ctl --socket /run/camscroll.sock status > "/mnt/sd-idle-status$round.json" 2>&1
    t0=$(now)
    pid=$(systemctl show camscroll.service -p MainPID --value)
    { show camscroll.service -p ActiveState -p SubState -p MainPID; echo "video_fds=$(video_fds "$pid")"; } \
      > "/mnt/sd-idle-during$round.txt"
  fi
  after=/mnt/sd-idle-after$round.txt
  : > "$after"
  closed=no
  for _ in $(seq 600); do
    n=$(video_fds "$pid")
    if [ "$n" = 0 ] && [ $closed = no ]; then echo "closed $(since "$t0")" >> "$after"; closed=yes; fi
    [ "$n" = gone ] && { echo "exited $(since "$t0")" >> "$after"; break; }
    sleep 0.05
  done
  for _ in $(seq 300); do
    case "$(systemctl show camscroll.service -p ActiveState --value)" in
      inactive|failed) echo "inactive $(since "$t0")" >> "$after"; break ;;
    esac
    sleep 0.1
  done
  show camscroll.service -p ActiveState -p SubState -p Result -p ExecMainStatus -p ExecMainCode -p NRestarts \
    > "/mnt/sd-idle-exited$round.txt"
  show camscroll.socket -p ActiveState -p SubState > "/mnt/sd-idle-socket$round.txt"
  if [ -S /run/camscroll.sock ]; then echo present; else echo gone; fi >> "/mnt/sd-idle-socket$round.txt"
  if [ "$round" = 1 ]; then
    # Nothing starts it again by itself (exit 0 is not a failure for Restart=on-failure).
    sleep 3
    show camscroll.service -p ActiveState -p NRestarts > "/mnt/sd-idle-later$round.txt"
  fi
done
systemctl stop camscroll.service camscroll.socket
journalctl -b -u camscroll.service -u camscroll.socket --no-pager -o verbose > /mnt/sd-journal.txt 2>&1
step done

# Runs under real systemd in the VM: the .deb installed with dpkg, its man pages and bash
# completion, the system and the user socket enabled, clients receiving events from vivid
# through socket activation, the wheel's user unit, then dpkg --remove and --purge. Leaves its
# findings in /mnt for tests/vm/main.rs.
set -u
step() { echo "== $*"; echo "$*" >> /mnt/deb-steps; }
uid=$(id -u tester)
as_tester() { runuser -u tester -- env XDG_RUNTIME_DIR="/run/user/$uid" "$@"; }
# Waits up to a minute for a command to succeed (a unit to become active under emulation).
wait_for() {
  local i
  for i in $(seq 60); do
    "$@" >/dev/null 2>&1 && return 0
    sleep 1
  done
  return 1
}
# Whether a unit's status says tracking (as the tester for --user).
tracking() {
  if [ "$1" = --user ]; then shift; as_tester systemctl --user show "$@" -p StatusText
  else systemctl show "$@" -p StatusText; fi | grep -q 'StatusText=tracking'
}

step install
# Which of the package's paths exist before it is installed (directories like /usr/bin).
dpkg-deb -c /root/camscroll.deb | awk '{print $6}' | sed -e 's|^\.||' -e 's|/$||' | while read -r p; do
  [ -n "$p" ] && [ -e "$p" ] && echo "$p"
done > /mnt/deb-before.txt
dpkg -i /root/camscroll.deb > /mnt/deb-install.log 2>&1
echo "dpkg -i exit $?" >> /mnt/deb-install.log
dpkg -L camscroll > /mnt/deb-files.txt
getent group camscroll > /mnt/deb-group.txt
# Installing enabled and started nothing.
for u in camscroll.socket camscroll.service; do
  echo "$u $(systemctl is-enabled "$u" 2>&1) $(systemctl is-active "$u" 2>&1)"
done > /mnt/deb-state.txt

step man
MANWIDTH=80 man camscroll > /mnt/deb-man.txt 2> /mnt/deb-man.err
MANWIDTH=80 man camscroll-run > /mnt/deb-man-run.txt 2>> /mnt/deb-man.err
MANWIDTH=80 man 5 camscroll.toml > /mnt/deb-man5.txt 2>> /mnt/deb-man.err
MANWIDTH=80 man 7 camscroll-protocol > /mnt/deb-man7.txt 2>> /mnt/deb-man.err

step completion
# As an interactive bash loads it: bash-completion finds the file by the command's name.
bash --norc -c 'source /usr/share/bash-completion/bash_completion
  __load_completion camscroll && complete -p camscroll
  COMP_WORDS=(camscroll ""); COMP_CWORD=1; COMP_LINE="camscroll "; COMP_POINT=10
  _camscroll camscroll "" camscroll && printf "%s\n" "${COMPREPLY[@]}"' > /mnt/deb-completion.txt 2>&1

step modprobe
modprobe vivid n_devs=1 node_types=0x1 || exit 1
# udev would give the node to group video (the VM has no udev).
chgrp video /dev/video0 && chmod 0660 /dev/video0
v4l2-ctl -d /dev/video0 -c test_pattern=10 -c osd_text_mode=2 -c horizontal_movement=1 -c vertical_movement=3

step system-socket
# A member of group camscroll may use the system socket; the first client starts the service.
usermod -a -G camscroll tester
systemctl enable --now camscroll.socket > /mnt/deb-enable.txt 2>&1
stat -c '%a %G %F' /run/camscroll.sock > /mnt/deb-socket.txt
runuser -u tester -- timeout -s INT 30 camscroll watch --json --socket /run/camscroll.sock --streams scroll,status > /mnt/deb-watch.jsonl 2> /mnt/deb-watch.err &
watcher=$!
wait_for tracking camscroll.service
sleep 3
systemctl show camscroll.service -p ActiveState -p SubState -p StatusText > /mnt/deb-show.txt
wait "$watcher"
systemctl stop camscroll.service
journalctl -b -u camscroll.service --no-pager -o verbose > /mnt/deb-journal.txt 2>&1

step user-socket
timeout 180 systemctl start "user@$uid.service"
systemctl show "user@$uid.service" -p ActiveState -p SubState -p Result > /mnt/deb-user-manager.txt 2>&1
as_tester timeout 60 systemctl --user enable --now camscroll.socket > /mnt/deb-user-enable.txt 2>&1
as_tester stat -c '%a %U %F' "/run/user/$uid/camscroll.sock" > /mnt/deb-user-socket.txt 2>&1
# The first connection starts the sandboxed user service, which under emulation can take
# longer than a client waits for its hello: wait until it answers, then watch.
wait_for as_tester camscroll ctl status
# The default socket of a user's client: $XDG_RUNTIME_DIR/camscroll.sock.
as_tester timeout -s INT 30 camscroll watch --json --streams scroll,status > /mnt/deb-user-watch.jsonl 2> /mnt/deb-user-watch.err &
watcher=$!
wait_for tracking --user camscroll.service
sleep 3
as_tester systemctl --user show camscroll.service -p ActiveState -p SubState -p StatusText > /mnt/deb-user-show.txt 2>&1
wait "$watcher"

step wheel
modprobe uinput && modprobe evdev || exit 1
# What the example udev rule 70-camscroll-uinput.rules does (the VM has no udev).
chgrp camscroll /dev/uinput && chmod 0660 /dev/uinput
as_tester timeout 90 systemctl --user start camscroll-wheel.service > /mnt/deb-wheel-start.txt 2>&1
sleep 2
{
  as_tester systemctl --user show camscroll-wheel.service -p ActiveState -p SubState -p StatusText
  echo "camscroll.socket $(as_tester systemctl --user is-active camscroll.socket)"
} > /mnt/deb-wheel.txt 2>&1
cat /sys/class/input/*/name > /mnt/deb-wheel-devices.txt 2>&1
as_tester timeout 60 systemctl --user stop camscroll-wheel.service
# The user's own enable link is the user's to remove (dpkg does not touch home directories).
as_tester timeout 60 systemctl --user disable --now camscroll.socket >> /mnt/deb-user-enable.txt 2>&1
journalctl -b "_UID=$uid" --no-pager > /mnt/deb-user-journal.txt 2>&1
timeout 60 systemctl stop "user@$uid.service"

step remove
# The system socket stays enabled: removing must stop it, purging must remove its links.
dpkg --remove camscroll > /mnt/deb-remove.log 2>&1
echo "dpkg --remove exit $?" >> /mnt/deb-remove.log
systemctl is-active camscroll.socket camscroll.service > /mnt/deb-removed.txt 2>&1
if [ -f /etc/camscroll/camscroll.toml ]; then echo "config kept"; fi >> /mnt/deb-removed.txt

step purge
dpkg --purge camscroll > /mnt/deb-purge.log 2>&1
echo "dpkg --purge exit $?" >> /mnt/deb-purge.log
# What is left: any path of the package (dpkg -L before the purge) that was not there before
# the install, and anything named after it in systemd's and dpkg's places (links, masks, state).
while read -r p; do
  [ "$p" != /. ] || continue
  [ -e "$p" ] || [ -L "$p" ] || continue
  grep -qxF "$p" /mnt/deb-before.txt || echo "$p"
done < /mnt/deb-files.txt > /mnt/deb-leftover.txt
find /etc /usr/lib/systemd /usr/lib/sysusers.d /var/lib/systemd /var/lib/dpkg/info /home/tester/.config \
  -name '*camscroll*' ! -name 'camscroll-vmtest*' >> /mnt/deb-leftover.txt 2>/dev/null
# Debian's way with system groups: kept on purge.
getent group camscroll > /mnt/deb-group-after.txt
step done

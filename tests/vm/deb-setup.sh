# Runs in the VM before systemd boots, in a writable overlay over the host's root: a user for
# the user units, and what a Debian system has that this host root lacks. The package itself
# is installed by the job (tests/vm/deb-job.sh), under systemd, as an admin would.
# tests/vm/main.rs prepends D (the .deb), B, R, K and V, and appends tests/vm/systemd-boot.sh.
set -eux
# The host root must not have camscroll already (the purge check compares against nothing).
if [ -e /usr/bin/camscroll ] || dpkg-query -W camscroll 2>/dev/null; then
  echo "camscroll is already installed on the host"
  exit 1
fi
cp "$D" /root/camscroll.deb
# What a Debian system has that this host root (a container image) lacks or changes: no
# policy-rc.d (the image's refuses every service action, so deb-systemd-invoke would not stop
# the units on removal), and the XDG_RUNTIME_DIR that pam_systemd gives a user manager (the VM
# runs no logind).
rm -f /usr/sbin/policy-rc.d
mkdir -p /etc/systemd/system/user@.service.d
printf '[Service]\nEnvironment=XDG_RUNTIME_DIR=/run/user/%%i\n' > /etc/systemd/system/user@.service.d/vm.conf
# No man-db index update in dpkg's trigger: under emulation, over 9p, it takes over ten
# minutes (man finds the pages without it).
rm -f /var/lib/man-db/auto-update
# A desktop user: the camera's group, as logind's ACL would give the session's user.
useradd -m -G video tester
# user@.service's PAM stack, as Debian's systemd ships it (this host root has none).
[ -e /etc/pam.d/systemd-user ] || printf '@include common-account\n@include common-session-noninteractive\n' > /etc/pam.d/systemd-user

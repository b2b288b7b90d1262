# Runs in the VM before systemd boots, in a writable overlay over the host's root: installs
# camscroll as a package would (binary, config, the shipped units, the sysusers group).
# tests/vm/main.rs prepends B (the binary), R (the repository), K and V (modules), and appends
# tests/vm/systemd-boot.sh (the modules, and the job as the boot target).
set -eux
install -m 0755 "$B" /usr/bin/camscroll
install -D -m 0644 "$R/config/camscroll.toml" /etc/camscroll/camscroll.toml
install -m 0644 "$R/systemd/camscroll.socket" "$R/systemd/camscroll.service" /etc/systemd/system/
install -D -m 0644 "$R/systemd/camscroll.sysusers.conf" /etc/sysusers.d/camscroll.conf
install -D -m 0644 "$R/systemd/camscroll-uinput.conf" /etc/systemd/system/camscroll.service.d/uinput.conf

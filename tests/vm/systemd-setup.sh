# Runs in the VM before systemd boots, in a writable overlay over the host's root: installs
# camscroll as a package would (binary, config, the shipped units, the sysusers group), the VM
# kernel's modules where modprobe looks, and the test job as the only thing the boot target
# starts. tests/vm/main.rs prepends B (the binary), R (the repository), K and V (modules).
set -eux
install -m 0755 "$B" /usr/bin/camscroll
install -D -m 0644 "$R/config/camscroll.toml" /etc/camscroll/camscroll.toml
install -m 0644 "$R/systemd/camscroll.socket" "$R/systemd/camscroll.service" /etc/systemd/system/
install -D -m 0644 "$R/systemd/camscroll.sysusers.conf" /etc/sysusers.d/camscroll.conf
install -D -m 0644 "$R/systemd/camscroll-uinput.conf" /etc/systemd/system/camscroll.service.d/uinput.conf
mkdir -p /lib/modules
rm -rf "/lib/modules/$V"
ln -s "$K/lib/modules/$V" "/lib/modules/$V"
cat > /etc/systemd/system/camscroll-vmtest.target <<'UNIT'
[Unit]
Description=camscroll VM test
Requires=basic.target camscroll-vmtest.service
After=basic.target
AllowIsolate=yes
UNIT
cat > /etc/systemd/system/camscroll-vmtest.service <<'UNIT'
[Unit]
Description=camscroll VM test job
After=basic.target
[Service]
Type=oneshot
ExecStart=/bin/bash -c '/bin/bash /mnt/systemd-job.sh > /mnt/job.log 2>&1; echo "vm: job exit $?" > /mnt/job.exit; systemctl poweroff --no-block'
StandardOutput=journal+console
UNIT
# The boot target: the test job only (no host services, no getty).
ln -sf camscroll-vmtest.target /etc/systemd/system/default.target
systemctl mask getty@ttyS0.service serial-getty@ttyS0.service console-getty.service 2>/dev/null || true
echo setup done

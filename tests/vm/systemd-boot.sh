# Appended to a systemd setup (tests/vm/systemd-setup.sh, tests/vm/deb-setup.sh) by
# tests/vm/main.rs: the VM kernel's modules where modprobe looks, and the test job
# (/mnt/systemd-job.sh) as the only thing the boot target starts (no host services, no getty).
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
ln -sf camscroll-vmtest.target /etc/systemd/system/default.target
systemctl mask getty@ttyS0.service serial-getty@ttyS0.service console-getty.service 2>/dev/null || true
echo setup done

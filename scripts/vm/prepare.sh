#!/usr/bin/env bash
# Prepares the VM for the real-driver tests: Debian's kernel (for its vivid and uinput modules)
# and a small initramfs that mounts the host's root read-only over 9p and runs a job in it.
# Usage: scripts/vm/prepare.sh CACHE_DIR     (cached: a second run with the same kernel is a no-op)
# Leaves CACHE_DIR/vmlinuz, CACHE_DIR/initramfs.gz, CACHE_DIR/kroot (the kernel's modules, for
# modprobe -d inside the VM) and CACHE_DIR/kernel-version.
set -euo pipefail
cache=$(realpath -m "${1:?usage: prepare.sh CACHE_DIR}")
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$cache"

# udev and libinput-tools: the libinput job (tests/vm/libinput-job.sh) runs them from the host root.
packages=(qemu-system-x86 busybox-static v4l-utils kmod cpio udev libinput-tools)
source "$here/../apt-missing.sh"
apt_install_missing vm "${packages[@]}"

# The kernel Debian currently ships (linux-image-amd64 depends on it).
pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$pkg" ] || { echo "vm: cannot find the kernel package behind linux-image-amd64" >&2; exit 1; }
version=${pkg#linux-image-}
if [ -f "$cache/kernel-version" ] && [ "$(cat "$cache/kernel-version")" = "$version" ] \
   && [ -f "$cache/initramfs.gz" ] && [ "$cache/initramfs.gz" -nt "$here/init" ]; then
  exit 0
fi
echo "vm: preparing kernel $version in $cache" >&2
rm -rf "$cache/kroot" "$cache/deb" "$cache/initramfs"
mkdir -p "$cache/deb"
(cd "$cache/deb" && apt-get download "$pkg" 2>/dev/null)
dpkg-deb -x "$cache"/deb/*.deb "$cache/kroot"
rm -rf "$cache/deb"
depmod -b "$cache/kroot" "$version"
cp "$cache/kroot/boot/vmlinuz-$version" "$cache/vmlinuz"

# The initramfs: static busybox, the modules for virtio and 9p, and the init script.
ir="$cache/initramfs"
mkdir -p "$ir"/{bin,dev,proc,sys,host,modules}
cp /bin/busybox "$ir/bin/busybox"
for m in virtio_pci 9pnet_virtio 9p overlay; do
  modprobe -d "$cache/kroot" -S "$version" --show-depends "$m" | awk '$1 == "insmod" {print $2}'
done | awk '!seen[$0]++' > "$ir/modules/order"
while read -r ko; do cp "$ko" "$ir/modules/"; done < "$ir/modules/order"
sed -i 's|.*/||' "$ir/modules/order"
cp "$here/init" "$ir/init"
chmod +x "$ir/init"
(cd "$ir" && find . | cpio -o -H newc --quiet | gzip -1 > "$cache/initramfs.gz")
rm -rf "$ir"
echo "$version" > "$cache/kernel-version"

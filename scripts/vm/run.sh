#!/usr/bin/env bash
# Boots the VM prepared by prepare.sh and runs JOB (a bash script) in it, as root, with the host's
# root read-only at / and OUT_DIR writable at /mnt. JOB is copied to OUT_DIR/job.sh; its output
# lands in OUT_DIR/job.log, its exit status in OUT_DIR/job.exit, the console in OUT_DIR/console.log.
# Usage: scripts/vm/run.sh CACHE_DIR JOB OUT_DIR [TIMEOUT_SECONDS]
# With VM_MODE=systemd, JOB is instead a setup script run in a writable overlay over the host
# root before real systemd boots there (see init); it must arrange for the job itself to run
# under systemd and to write OUT_DIR/job.exit before it powers off.
set -euo pipefail
cache=$(realpath "${1:?usage: run.sh CACHE_DIR JOB OUT_DIR [TIMEOUT]}")
job=${2:?job}
out=$(realpath -m "${3:?out dir}")
timeout=${4:-600}
mkdir -p "$out"
rm -f "$out/job.exit" "$out/job.log"
append="console=ttyS0 panic=-1 quiet loglevel=4"
if [ "${VM_MODE:-job}" = systemd ]; then
  cp "$job" "$out/setup.sh"
  append="$append camscroll.mode=systemd systemd.show_status=0"
else
  cp "$job" "$out/job.sh"
fi
# The VM mounts fresh tmpfs on /tmp and /run (and systemd empties /tmp at boot), hiding whatever
# the host keeps there: a checkout or cache below them is shared on its own and mounted read-only
# at the same path.
repo=$(cd "$(dirname "$0")/../.." && pwd)
shares=()
for dir in "$repo" "$cache"; do
  case "$dir/" in
    /tmp/*|/run/*) ;;
    *) continue ;;
  esac
  case "$dir" in
    *[!A-Za-z0-9._/+-]*) echo "vm: cannot share $dir: only letters, digits and ._/+- are allowed in its path" >&2; exit 1 ;;
  esac
  covered=no
  for s in "${shares[@]}"; do case "$dir/" in "$s"/*) covered=yes ;; esac; done
  [ "$covered" = yes ] || shares+=("$dir")
done
virtfs=()
for i in "${!shares[@]}"; do
  virtfs+=(-virtfs "local,path=${shares[$i]},mount_tag=share$i,security_model=none,readonly=on,multidevs=remap")
done
if [ ${#shares[@]} -gt 0 ]; then
  append="$append camscroll.shares=$(IFS=,; echo "${shares[*]}")"
fi
# Software emulation: KVM here cannot boot a stock kernel.
timeout "$timeout" qemu-system-x86_64 -accel tcg,thread=multi -smp 2 -m 1536 -nographic -no-reboot \
  -kernel "$cache/vmlinuz" -initrd "$cache/initramfs.gz" \
  -append "$append" \
  -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
  -virtfs local,path="$out",mount_tag=out,security_model=none "${virtfs[@]}" \
  -monitor none -serial stdio < /dev/null > "$out/console.log" 2>&1 || true
if [ ! -f "$out/job.exit" ]; then
  echo "vm: the job did not finish; console:" >&2
  tail -n 40 "$out/console.log" >&2
  exit 1
fi

#!/usr/bin/env bash
# Installs what camscroll needs to build on Debian 12 (or later) and builds it.
# Usage: scripts/setup.sh [--no-build]
set -euo pipefail
cd "$(dirname "$0")/.."

# systemd: systemd-analyze and systemd-socket-activate for the service tests.
# qemu-system-x86 busybox-static v4l-utils kmod cpio: the VM of the real-driver test (tests/vm).
# python3 socat: the example clients; tmux: the terminal viewer's test.
# lintian man-db bash-completion: the package's checks (scripts/package.sh --check, tests/vm).
# udev libinput-tools: libinput reading the virtual wheel in the VM (tests/vm/libinput.rs).
packages=(libopencv-dev clang libclang-dev pkg-config build-essential povray fonts-dejavu-core systemd
          qemu-system-x86 busybox-static v4l-utils kmod cpio python3 socat tmux
          lintian man-db bash-completion udev libinput-tools)
source scripts/apt-missing.sh
apt_install_missing setup "${packages[@]}"

if ! command -v cargo >/dev/null 2>&1; then
  [ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is missing; install a Rust toolchain (1.88 or newer), e.g. with rustup" >&2
  exit 1
fi

if [ "${1:-}" != "--no-build" ]; then
  cargo build --release --locked
fi

#!/usr/bin/env bash
# Sets up a Debian 12 (or later) machine for camscroll, in two layers, and builds it.
# Usage: scripts/setup.sh [--tests] [--no-build]
#        scripts/setup.sh --list run|tests    (print a layer's packages, one a line; no install)
#   (no flag)  what building and running need: the demo's layer (scripts/demo.sh)
#   --tests    that and what the tests add (scripts/test.sh)
set -euo pipefail
cd "$(dirname "$0")/.."

# Build and run. OpenCV: only the -dev packages of the modules the opencv crate is built with
# (Cargo.toml's opencv features, plus core; .cargo/config.toml points the crate at them, so
# the 1 GB libopencv-dev meta package is not needed). clang and libclang-dev: the opencv
# crate's binding generator and the v4l2 bindings (bindgen). build-essential: its C++ wrapper.
run_packages=(build-essential clang libclang-dev
              libopencv-core-dev libopencv-imgproc-dev libopencv-video-dev)
# What the tests add:
# povray fonts-dejavu-core: rendering the test scenes and the benchmarks' plots.
# systemd: systemd-analyze and systemd-socket-activate for the service tests.
# qemu-system-x86 busybox-static v4l-utils kmod cpio: the VM of the real-driver test (tests/vm).
# python3 socat: the example clients; tmux: the terminal viewer's test.
# lintian man-db bash-completion: the package's checks (scripts/package.sh --check, tests/vm).
# udev libinput-tools: libinput reading the virtual wheel in the VM (tests/vm/libinput.rs).
test_packages=(povray fonts-dejavu-core systemd
               qemu-system-x86 busybox-static v4l-utils kmod cpio python3 socat tmux
               lintian man-db bash-completion udev libinput-tools)

tests=0 build=1
while [ $# -gt 0 ]; do
  case $1 in
    --tests) tests=1 ;;
    --no-build) build=0 ;;
    --list)
      case ${2:-} in
        run) printf '%s\n' "${run_packages[@]}" ;;
        tests) printf '%s\n' "${test_packages[@]}" ;;
        *) echo "setup: --list needs run or tests" >&2; exit 2 ;;
      esac
      exit 0 ;;
    *) echo "setup: unknown argument '$1' (usage: scripts/setup.sh [--tests] [--no-build] | --list run|tests)" >&2
       exit 2 ;;
  esac
  shift
done

# Rust first (before minutes of apt): cargo found, and new enough for Cargo.toml's rust-version.
rustup_fix="install it with rustup: curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh"
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is missing; $rustup_fix" >&2
  exit 1
fi
need=$(sed -n 's/^rust-version = "\(.*\)"/\1/p' Cargo.toml)
have=$(rustc --version 2>/dev/null | awk '{print $2}')
if [ -z "$have" ] || [ "$(printf '%s\n%s\n' "$need" "$have" | sort -V | head -n1)" != "$need" ]; then
  if command -v rustup >/dev/null 2>&1; then
    fix="update it: rustup update stable"
  else
    fix="$rustup_fix (Debian's own rustc and cargo are older; apt remove them first)"
  fi
  echo "setup: Rust ${have:-?} ($(command -v rustc || echo 'no rustc')) is older than $need, the" \
       "rust-version in Cargo.toml (edition 2024 needs 1.85 or newer); $fix" >&2
  exit 1
fi

packages=("${run_packages[@]}")
[ "$tests" = 1 ] && packages+=("${test_packages[@]}")
source scripts/apt-missing.sh
apt_install_missing setup "${packages[@]}"

if [ "$build" = 1 ]; then
  cargo build --release --locked
fi

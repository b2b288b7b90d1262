#!/usr/bin/env bash
# Sets up the machine and runs every check: formatting, clippy, docs, and all tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --tests --no-build
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
rustup component add rustfmt clippy >/dev/null 2>&1 || true

echo "== cargo fmt --check" >&2
cargo fmt --all -- --check
cargo fmt --manifest-path fuzz/Cargo.toml --all -- --check
echo "== cargo clippy" >&2
cargo clippy --release --locked --all-targets -- -D warnings
# The fuzz targets (their own workspace; running them needs cargo-fuzz: fuzz/run.sh).
cargo clippy --release --locked --manifest-path fuzz/Cargo.toml --target-dir target --all-targets -- -D warnings
echo "== cargo doc" >&2
RUSTDOCFLAGS="-D warnings" cargo doc --release --locked --no-deps
echo "== package (the .deb the VM test installs; lintian fails it on any error)" >&2
bash scripts/package.sh --check
echo "== cargo test" >&2
cargo test --release --locked

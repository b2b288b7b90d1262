#!/usr/bin/env bash
# Sets up the machine and runs every check: formatting, clippy, docs, the package, and all
# tests. Prints the time of each stage at the end, and the tests that were skipped (a test
# that cannot run here, as one needing root, says so and is counted; it never passes silently).
set -euo pipefail
cd "$(dirname "$0")/.."

stages=()
stage() { # NAME COMMAND...: runs COMMAND, timing it
  local name=$1 start=$SECONDS
  shift
  echo "== $name" >&2
  "$@"
  stages+=("$(printf '%-12s %5d s' "$name" $((SECONDS - start)))")
}
summary() {
  local rc=$?
  echo "== stages (${SECONDS} s in all)" >&2
  for s in "${stages[@]}"; do echo "  $s" >&2; done
  if [ -s "$CAMSCROLL_SKIP_LOG" ]; then
    echo "== $(wc -l < "$CAMSCROLL_SKIP_LOG") tests skipped:" >&2
    sed 's/^/  /' "$CAMSCROLL_SKIP_LOG" >&2
  fi
  [ "$rc" -eq 0 ] || echo "== failed (exit $rc)" >&2
}

mkdir -p target
export CAMSCROLL_SKIP_LOG=$PWD/target/tests-skipped.log
: > "$CAMSCROLL_SKIP_LOG"
trap summary EXIT

stage setup scripts/setup.sh --tests --no-build
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
rustup component add rustfmt clippy >/dev/null 2>&1 || true

fmt() {
  cargo fmt --all -- --check
  cargo fmt --manifest-path fuzz/Cargo.toml --all -- --check
}
clippy() {
  cargo clippy --release --locked --all-targets -- -D warnings
  # The fuzz targets (their own workspace; running them needs cargo-fuzz: fuzz/run.sh).
  cargo clippy --release --locked --manifest-path fuzz/Cargo.toml --target-dir target --all-targets -- -D warnings
}
stage fmt fmt
stage clippy clippy
stage doc env RUSTDOCFLAGS="-D warnings" cargo doc --release --locked --no-deps
# The .deb the VM test installs; lintian fails it on any error.
stage package bash scripts/package.sh --check
# Unit and integration tests, then the VM's (tests/vm: its own binary, run last and alone).
stage test-crates cargo test --release --locked --workspace --exclude camscroll
stage test-doc cargo test --release --locked -p camscroll --doc
stage test-it cargo test --release --locked -p camscroll --lib --bins --test it --examples
stage test-vm cargo test --release --locked -p camscroll --test vm

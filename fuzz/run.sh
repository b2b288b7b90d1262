#!/usr/bin/env bash
# Runs a fuzz target on stable Rust: bash fuzz/run.sh TARGET [SECONDS]  (TARGET: request, y4m, mjpeg)
# Needs cargo-fuzz (cargo install cargo-fuzz). The corpus grows in fuzz/corpus/TARGET (not
# committed), seeded from fuzz/seeds/TARGET; crashes land in fuzz/artifacts/TARGET. Copy a
# crash into fuzz/regressions/TARGET/ once fixed: tests/it/fuzz_regressions.rs replays them.
set -euo pipefail
cd "$(dirname "$0")"
target=${1:?usage: fuzz/run.sh request|y4m|mjpeg [SECONDS]}
seconds=${2:-600}
mkdir -p "corpus/$target"
cargo fuzz run --sanitizer none "$target" "corpus/$target" "seeds/$target" -- \
    -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=10

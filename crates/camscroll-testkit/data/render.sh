#!/usr/bin/env bash
# Renders the accuracy benchmark's scene (crates/camscroll-testkit/data/scene/room.pov) with POV-Ray.
# Usage: crates/camscroll-testkit/data/render.sh WIDTH HEIGHT OUTDIR [FRAMES [VARIANT]]
# Writes OUTDIR/fNN.ppm (binary PPM), one per frame (default 100), camera on the closed
# rectangle of the scene file. Needs the Debian package povray.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
w="$1"; h="$2"; out="$3"; frames="${4:-100}"; variant="${5:-0}"
command -v povray >/dev/null || { echo "render.sh: povray is not installed (apt-get install povray)" >&2; exit 1; }
mkdir -p "$out"
# Leg: frames per side of the rectangle, so that the path closes after FRAMES frames.
leg=$(( frames / 4 ))
povray +I"$here/scene/room.pov" +O"$out/f.ppm" +FP +W"$w" +H"$h" \
  +KFI0 +KFF$((frames - 1)) +KI0 +KF$((frames - 1)) \
  Declare=Leg="$leg" Declare=Variant="$variant" \
  -D +A0.1 +AM2 +R2 +L"$here/../../../fixtures/photos" -GA +WT2 >/dev/null 2>&1 \
  || { echo "render.sh: povray failed (run it by hand without -GA to see why)" >&2; exit 1; }

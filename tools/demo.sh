#!/usr/bin/env bash
# `make demo`: the spool pluck test with strip-theory added mass (a few minutes at most on 2 cores):
# vacuum modes of the structure, its wet modes with the fluid's added-mass operator, the coupled MPMD pluck
# run, and the identified frequency table (vacuum | pluck test | wet eigen-analysis).
set -euo pipefail
cd "$(dirname "$0")/.."
FSI=.venv/bin/fsi
CASE=cases/spool_pluck.yaml
OUT=results/spool_pluck
echo "== 1/4 vacuum modes: fsi modes $CASE --output $OUT"
$FSI modes "$CASE" --output "$OUT"
echo
echo "== 2/4 wet modes (the fluid's added-mass operator, MPMD): fsi modes $CASE --wet --output $OUT"
$FSI modes "$CASE" --wet --output "$OUT"
echo
echo "== 3/4 coupled pluck run (timoshenko + strip_theory, Aitken): fsi run $CASE"
echo "==     then 4/4 the pluck-test analysis (output.postprocess: true) prints the frequency table"
$FSI run "$CASE" --output "$OUT"
echo
echo "Results in $OUT: summary.json, history.h5, modes.json, modes.png, wet_modes.json, wet_modes.png,"
echo "  frequencies.md, frf.png, displacement.png"

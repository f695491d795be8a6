#!/usr/bin/env bash
# `make demo`: the spool pluck test with strip-theory added mass (a few minutes at most on 2 cores):
# vacuum modes of the structure, the coupled MPMD pluck run, and the identified frequency table.
set -euo pipefail
cd "$(dirname "$0")/.."
FSI=.venv/bin/fsi
CASE=cases/spool_pluck.yaml
OUT=results/spool_pluck
echo "== 1/3 vacuum modes: fsi modes $CASE --output $OUT"
$FSI modes "$CASE" --output "$OUT"
echo
echo "== 2/3 coupled pluck run (timoshenko + strip_theory, Aitken): fsi run $CASE"
echo "==     then 3/3 the pluck-test analysis (output.postprocess: true) prints the frequency table"
$FSI run "$CASE" --output "$OUT"
echo
echo "Results in $OUT: summary.json, history.h5, modes.json, modes.png, frequencies.md, frf.png, displacement.png"

#!/usr/bin/env bash
# `make seed`: the seed experiment -- the Navier-Stokes pluck test of the spool
# (cases/spool_pluck_navier_stokes.yaml, 20 s, 2000 steps, 2 fluid ranks) -- run to its end or resumed from
# its latest checkpoint, then the frequency table. HOURS on 2 cores: the progress line shows the ETA.
# Interrupt it any time (Ctrl-C, SIGTERM): the next `make seed` continues from the last checkpoint (every 25
# steps; a final one only if the solvers answer within 2 s, not in the middle of a ~4 s coupling iteration).
# Arguments go to `fsi run` (e.g. --set output.checkpoint_interval=50: output keys may change between the run
# and its resumption, physics keys may not).
#   1. vacuum modes of the structure                         fsi modes
#   2. wet modes with DNV strip theory (C_a with the seabed) fsi modes --wet   (the strip-theory column)
#      and with the Navier-Stokes added-mass operator         fsi modes --wet   (the wet eigen-analysis column)
#   3. the Navier-Stokes pluck run                           fsi run [--restart]
#   4. the table: vacuum | strip theory (DNV) | wet eigen (navier_stokes) | Navier-Stokes pluck test
#                                                            fsi postprocess --compare A --compare B
set -euo pipefail
cd "$(dirname "$0")/.."
FSI=.venv/bin/fsi
CASE=cases/spool_pluck_navier_stokes.yaml
STRIP=cases/spool_pluck.yaml
OUT=${SEED_OUTPUT:-results/seed}
STRIP_OUT="$OUT-strip-theory"     # beside the run folder: `fsi run --force` empties the run folder
WET_OUT="$OUT-wet-navier-stokes"
DNV=(--set fluid.added_mass_coefficient=wall --set fluid.wall_height=0.0 --set fluid.wall_normal=y)

if [ ! -f "$STRIP_OUT/wet_modes.json" ]; then
  echo "== 1-2/4 vacuum modes and DNV strip-theory wet modes: fsi modes $STRIP --wet"
  $FSI modes "$STRIP" --wet "${DNV[@]}" --output "$STRIP_OUT"
fi
if [ ! -f "$WET_OUT/wet_modes.json" ]; then
  echo "== 2/4 wet modes with the Navier-Stokes added-mass operator (~6 min): fsi modes $CASE --wet"
  $FSI modes "$CASE" --wet --output "$WET_OUT"
fi

status=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1])).get('status', ''))" \
         "$OUT/summary.json" 2>/dev/null || true)
if [ "$status" = "completed" ]; then
  echo "== 3/4 the Navier-Stokes pluck run is complete ($OUT/summary.json)"
elif compgen -G "$OUT/checkpoints/step_*/complete" > /dev/null; then
  echo "== 3/4 resuming the Navier-Stokes pluck run: fsi run $CASE --restart $OUT"
  $FSI run "$CASE" --output "$OUT" --restart "$OUT" --set output.postprocess=false "$@"
else
  echo "== 3/4 the Navier-Stokes pluck run (hours): fsi run $CASE --output $OUT"
  $FSI run "$CASE" --output "$OUT" --force --set output.postprocess=false "$@"
fi

echo "== 4/4 frequency table: fsi postprocess $OUT --compare $STRIP_OUT/wet_modes.json --compare $WET_OUT/wet_modes.json"
$FSI postprocess "$OUT" --compare "$STRIP_OUT/wet_modes.json" --compare "$WET_OUT/wet_modes.json"

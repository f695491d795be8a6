"""Checkpoints of a coupled run and `fsi run CASE --restart DIR` (docs/design.md §5).

Every `output.checkpoint_interval` steps, after the step's history row is flushed, each solver rank writes
its committed state (`checkpoint()`) to `checkpoints/step_<n>/<role>_rank<r>.npz` and the coupler writes its
own (`coupler_state.pkl`: the coupling scheme's predictor history and acceleration state, counters); the
file `complete` is written last, so an interrupted checkpoint is never used. The last `KEEP` are kept.
A restart reads them back and continues, appending to a history truncated (or copied) to that step: the
run then continues to the same result as an uninterrupted one.
"""
from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

from coupler.case import CaseError

KEEP = 2
STATE_FILE = "coupler_state.pkl"
MARKER = "complete"


def step_folder(results: Path, step: int) -> Path:
    return results / "checkpoints" / f"step_{step:08d}"


def write_coupler_state(folder: Path, state: dict) -> None:
    tmp = folder / (STATE_FILE + ".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, folder / STATE_FILE)
    (folder / MARKER).write_text(f"step {state['step']}\n")


def prune(results: Path, keep: int = KEEP) -> None:
    complete = sorted(p for p in (results / "checkpoints").glob("step_*") if (p / MARKER).exists())
    for old in complete[:-keep]:
        shutil.rmtree(old, ignore_errors=True)


def resolve(path) -> Path:
    """The checkpoint folder meant by `--restart PATH`: a checkpoint folder, or a results folder (its latest
    complete checkpoint). Raises CaseError (exit code 2) when there is none."""
    path = Path(path)
    if (path / MARKER).exists() and (path / STATE_FILE).exists():
        return path
    candidates = sorted(p for p in (path / "checkpoints").glob("step_*") if (p / MARKER).exists())
    if candidates:
        return candidates[-1]
    raise CaseError(f"--restart {path}: no complete checkpoint there (expected a results folder with "
                    f"checkpoints/step_*/ or one such folder; set output.checkpoint_interval to write them)")


def read_coupler_state(folder: Path, case) -> dict:
    # Only files this program wrote are unpickled: a checkpoint folder is as trusted as the results folder.
    with open(folder / STATE_FILE, "rb") as f:
        state = pickle.load(f)
    if abs(state["dt"] - case["time"]["dt"]) > 1e-12 * state["dt"]:
        raise CaseError(f"--restart {folder}: the checkpoint was written with time.dt = {state['dt']} s, the case "
                        f"has {case['time']['dt']} s")
    ranks = {"fluid": case["fluid"]["ranks"], "structure": case["structure"]["ranks"]}
    if state["ranks"] != ranks:
        raise CaseError(f"--restart {folder}: the checkpoint has ranks {state['ranks']}, the case {ranks}")
    if state["step"] * state["dt"] >= case["time"]["end"] * (1 - 1e-12):
        raise CaseError(f"--restart {folder}: the checkpoint is at t = {state['step'] * state['dt']:.6g} s, "
                        f"not before time.end = {case['time']['end']} s")
    return state

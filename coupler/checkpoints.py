"""Checkpoints of a coupled run and `fsi run CASE --restart DIR` (docs/design.md §5).

Every `output.checkpoint_interval` steps, after the step's history row is flushed, each solver rank writes
its committed state (`checkpoint()`) to `checkpoints/step_<n>/<role>_rank<r>.npz` and the coupler writes its
own (`coupler_state.pkl`: the coupling scheme's predictor history and acceleration state, counters), then
`manifest.json` (SHA-256 of every file, the case's physics keys, see `coupler.results.physics`); the file
`complete` is written last, so an interrupted checkpoint is never used. The last `KEEP` are kept.

A restart verifies before anything is changed (`select`): the manifest's checksums, the physics (a case
whose physics differs from the checkpoint's is refused, listing the differing keys; output and end-time
changes are allowed), dt, ranks, and that the checkpoint's history has its rows. Given a results folder, a
corrupt latest checkpoint falls back to the previous complete one (saying so); given a checkpoint folder,
or with no other left, the restart is refused naming the file. The coupler then reads the states back and
continues, appending to a history truncated (or copied) to that step only once every state has loaded: the
run continues to the same result as an uninterrupted one.
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from pathlib import Path

from coupler.case import CaseError

KEEP = 2
STATE_FILE = "coupler_state.pkl"
MANIFEST = "manifest.json"
MARKER = "complete"


def step_folder(results: Path, step: int) -> Path:
    return results / "checkpoints" / f"step_{step:08d}"


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_coupler_state(folder: Path, state: dict, physics: dict | None = None) -> None:
    """The coupler's state, then the manifest of the folder's files, then the `complete` marker."""
    tmp = folder / (STATE_FILE + ".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, folder / STATE_FILE)
    files = {p.name: sha256(p) for p in sorted(folder.iterdir())
             if p.is_file() and p.name not in (MANIFEST, MARKER) and ".tmp" not in p.name}
    manifest = {"step": state["step"], "files": files, "physics": physics or {}}
    tmp = folder / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    os.replace(tmp, folder / MANIFEST)
    (folder / MARKER).write_text(f"step {state['step']}\n")


def prune(results: Path, keep: int = KEEP) -> None:
    complete = sorted(p for p in (results / "checkpoints").glob("step_*") if (p / MARKER).exists())
    for old in complete[:-keep]:
        shutil.rmtree(old, ignore_errors=True)


def verify_files(folder: Path) -> str | None:
    """None if the checkpoint's files are whole, else what is wrong (naming the file)."""
    manifest_path = folder / MANIFEST
    if not manifest_path.exists():
        return None if (folder / STATE_FILE).exists() else f"{folder / STATE_FILE}: missing"   # before manifests
    try:
        manifest = json.loads(manifest_path.read_text())
        files = manifest["files"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"{manifest_path}: unreadable ({exc})"
    for name, digest in files.items():
        path = folder / name
        try:
            if sha256(path) != digest:
                return f"{path}: checksum mismatch (the file was changed or cut short)"
        except OSError as exc:
            return f"{path}: {exc.strerror or exc}"
    return None


def _candidates(path: Path) -> tuple[list[Path], bool]:
    """(complete checkpoint folders, newest first; whether `path` is a results folder)."""
    if (path / MARKER).exists():
        return [path], False
    found = sorted((p for p in (path / "checkpoints").glob("step_*") if (p / MARKER).exists()), reverse=True)
    return found, True


def select(path, case) -> tuple[Path, dict, list[str]]:
    """The checkpoint `--restart PATH` means, verified: (folder, coupler state, notes to print). PATH is a
    checkpoint folder or a results folder (its latest complete checkpoint, or the previous one when the
    latest is corrupt). Raises CaseError (exit code 2) naming the file when there is no usable one."""
    path = Path(path)
    candidates, results_folder = _candidates(path)
    if not candidates:
        raise CaseError(f"--restart {path}: no complete checkpoint there (expected a results folder with "
                        f"checkpoints/step_*/ or one such folder; set output.checkpoint_interval to write them)")
    notes, problems = [], []
    for folder in candidates:
        problem = verify_files(folder)
        state = None
        if problem is None:
            try:
                state = read_coupler_state(folder, case, notes)
            except _Corrupt as exc:
                problem = str(exc)
        if problem is None:
            if problems:
                notes.append(f"fsi: --restart: {problems[-1]}; using the previous complete checkpoint {folder}")
            return folder, state, notes
        problems.append(problem)
        if not results_folder:
            break
    raise CaseError(f"--restart {path}: no usable checkpoint: " + "; ".join(problems))


def physics_differences(stored: dict, data: dict) -> tuple[list[str], str]:
    """(the differences between a checkpoint's physics and a case's, a note on keys the checkpoint predates).
    A checkpoint written before a key existed, or before null defaults were recorded as the values they
    resolve to, has the key absent or null: that is compatible when the case leaves the key at its default
    too, and the note says which keys and the values now used."""
    from coupler.results import physics, physics_diff

    current, as_written = physics(data), physics(data, effective=False)
    older = sorted(k for k in current if stored.get(k) is None and as_written.get(k) is None
                   and (k not in stored or current[k] is not None))
    note = (f"the checkpoint (written by an older fsi) has no resolved value of {', '.join(older)}; the case "
            f"leaves them at their defaults ({', '.join(f'{k} = {current[k]!r}' for k in older)})" if older else "")
    return physics_diff({**stored, **{k: current[k] for k in older}}, current), note


class _Corrupt(Exception):
    """A checkpoint file that cannot be read (as opposed to one that does not fit the case: CaseError)."""


def read_coupler_state(folder: Path, case, notes: list[str]) -> dict:
    """The coupler's state of a checkpoint, checked against the case (physics, dt, ranks, end time, the
    history it continues; a note on keys an older fsi did not record goes to `notes`). Only files this
    program wrote are unpickled (after their checksum held): a checkpoint folder is as trusted as the
    results folder."""
    from coupler.results import history_extent

    try:
        with open(folder / STATE_FILE, "rb") as f:
            state = pickle.load(f)
        state["step"], state["dt"]
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a damaged file
        raise _Corrupt(f"{folder / STATE_FILE}: unreadable ({type(exc).__name__}: {exc})") from None
    try:
        stored = json.loads((folder / MANIFEST).read_text()).get("physics")
    except (OSError, ValueError):
        stored = None
    if stored:
        differences, older = physics_differences(stored, case.data)
        if older:
            notes.append(f"fsi: --restart {folder}: {older}")
        if differences:
            raise CaseError(f"--restart {folder}: the case's physics differs from the checkpoint's (only output "
                            f"and time.end may change): " + "; ".join(differences))
    if abs(state["dt"] - case["time"]["dt"]) > 1e-12 * state["dt"]:
        raise CaseError(f"--restart {folder}: the checkpoint was written with time.dt = {state['dt']} s, the case "
                        f"has {case['time']['dt']} s")
    ranks = {"fluid": case["fluid"]["ranks"], "structure": case["structure"]["ranks"]}
    if state["ranks"] != ranks:
        raise CaseError(f"--restart {folder}: the checkpoint has ranks {state['ranks']}, the case {ranks}")
    if state["step"] * state["dt"] >= case["time"]["end"] * (1 - 1e-12):
        raise CaseError(f"--restart {folder}: the checkpoint is at t = {state['step'] * state['dt']:.6g} s, "
                        f"not before time.end = {case['time']['end']} s")
    history = Path(state["results"]) / "history.h5"
    rows, _ = history_extent(history.parent)
    if rows < state["step"]:
        raise CaseError(f"--restart {folder}: the checkpoint is at step {state['step']}, but {history} has "
                        f"{rows} complete rows (missing or damaged); it cannot be continued")
    return state

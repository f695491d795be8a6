"""Ownership of a results folder (README "Reliability"): one run at a time, never another case's folder.

* `RunLock`: `fsi run` and `fsi modes --wet` take an exclusive `flock` on `<results>/.fsi-run.lock` before
  they touch anything in the folder and hold it to the end; the file names the holder (command, pid, host,
  start, case). A second run
  is refused (exit 2) with that name and changes nothing. The kernel drops the lock with its holder, so a
  killed run leaves no stale lock. The coupler started by `fsi run` finds its parent's lock
  (`FSI_RUN_LOCK_PID`); started by hand (`mpiexec ... python -m coupler`), it takes the lock itself.
* `claim`: a folder that holds another case's results (its `case.yaml` has another case name or other
  physics) or results of unknown origin is refused unless `--force`, which empties it first.
* `physics`: the keys of a case that determine the computed solution (everything but the output section,
  the name and description, time.end, rank counts and the coupling timeouts), flattened to dotted keys, a
  null default as the value the solver resolves it to (the registry's `effective`); checkpoints store them
  and a restart with other physics is refused.
* `history_extent`: rows and last time of `history.h5`, whatever state the folder is in (never raises).
"""
from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import shutil
import socket
import time
from pathlib import Path

import yaml

from coupler.case import CaseError

LOCK_NAME = ".fsi-run.lock"
LOCK_ENV = "FSI_RUN_LOCK_PID"
RESULT_MARKERS = ("case.yaml", "summary.json", "history.h5")
NOT_PHYSICS = {("case",), ("description",), ("output",), ("time", "end"), ("fluid", "ranks"),
               ("structure", "ranks"), ("coupling", "startup_timeout_s"), ("coupling", "stop_timeout_s"),
               ("coupling", "solve_timeout_s")}


def physics(data: dict, effective: bool = True) -> dict:
    """{dotted key: value} of the case's physics (see the module text); `effective=False`: null defaults
    as null."""
    out = {}

    def walk(node, path):
        if path in NOT_PHYSICS:
            return
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, path + (str(k),))
        else:
            out[".".join(path)] = node

    walk(data, ())
    if not effective:
        return out
    from coupler import registry  # local import: the registry imports solver schema modules lazily

    for role in ("fluid", "structure"):
        section = data.get(role)
        if isinstance(section, dict) and isinstance(section.get("solver"), str):
            out.update({f"{role}.{k}": v for k, v in
                        registry.solver_effective(role, section["solver"], section).items()})
    return out


def physics_diff(old: dict, new: dict) -> list[str]:
    """Dotted keys whose values differ (floats compared to 1e-12 relative), as `key: old -> new`."""
    def same(a, b):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
            return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0) or a == b
        if isinstance(a, list) and isinstance(b, list):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
        return a == b

    keys = sorted(set(old) | set(new))
    missing = "(not set)"
    return [f"{k}: {old.get(k, missing)!r} -> {new.get(k, missing)!r}" for k in keys
            if not same(old.get(k, missing), new.get(k, missing))]


def _describe_os_error(exc: OSError) -> str:
    return exc.strerror or str(exc)


def make_folder(results: Path) -> None:
    """Create the results folder; CaseError (exit 2) when the path cannot be one."""
    try:
        if results.exists() and not results.is_dir():
            raise CaseError(f"--output {results}: is a file, not a folder")
        results.mkdir(parents=True, exist_ok=True)
    except CaseError:
        raise
    except OSError as exc:
        raise CaseError(f"--output {results}: cannot create the results folder ({_describe_os_error(exc)})") from None


class RunLock:
    """The exclusive lock of one run on a results folder (see the module text)."""

    def __init__(self, results: Path):
        self.path = Path(results) / LOCK_NAME
        self.fd = None

    def holder(self) -> str:
        try:
            info = json.loads(self.path.read_text() or "{}")
        except (OSError, ValueError):
            info = {}
        if not info:
            return "another process"
        return (f"`{info.get('command', 'fsi run')}` of case {info.get('case')!r}, pid {info.get('pid')} on "
                f"{info.get('host')}, started {info.get('started')}")

    def held_by(self, pid: int) -> bool:
        try:
            return json.loads(self.path.read_text()).get("pid") == pid
        except (OSError, ValueError, AttributeError):
            return False

    def unnamed(self) -> bool:
        try:
            return self.path.stat().st_size == 0
        except OSError:
            return False

    def acquire(self, case_name: str, command: str = "fsi run") -> "RunLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise CaseError(f"--output {self.path.parent}: cannot write in the results folder "
                            f"({_describe_os_error(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise CaseError(f"--output {self.path.parent}: the results folder is in use by {self.holder()}; "
                                f"wait for it or choose another --output") from None
            raise CaseError(f"--output {self.path.parent}: cannot lock the results folder "
                            f"({_describe_os_error(exc)})") from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "case": case_name, "command": command,
                "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        except OSError as exc:          # a full disk: the lock holds, only its note is missing
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                os.close(fd)
                raise CaseError(f"--output {self.path.parent}: cannot write in the results folder "
                                f"({_describe_os_error(exc)})") from None
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            try:
                os.close(self.fd)          # closing drops the flock; the file stays (a reader may hold it)
            except OSError:
                pass
            self.fd = None


def _previous_case(results: Path) -> dict | None:
    """The resolved case of the run that wrote the folder, {} when unreadable, None when none."""
    path = results / "case.yaml"
    if not path.exists():
        return None
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, yaml.YAMLError):
        return {}
    return data if isinstance(data, dict) else {}


def claim(results: Path, case, force: bool, restart_folder: Path | None = None) -> list[str]:
    """Refuse (CaseError) a folder with another case's results unless `force`; with `force` empty it.
    Returns notes to print. Call with the lock held."""
    present = [m for m in RESULT_MARKERS if (results / m).exists()]
    if not present:
        return []
    previous = _previous_case(results)
    if previous:
        differences = ([f"case: {previous.get('case')!r} -> {case['case']!r}"]
                       if previous.get("case") != case["case"] else [])
        differences += physics_diff(physics(previous), physics(case.data))
    else:
        differences = ["case.yaml is missing or unreadable (results of unknown origin)"]
    if not differences:
        return []
    if not force:
        shown = "; ".join(differences[:5]) + (f"; ... ({len(differences)} differences)" if len(differences) > 5 else "")
        raise CaseError(f"--output {results}: the folder holds the results of another run ({shown}); choose "
                        f"another --output, or add --force to start it clean")
    if restart_folder is not None and _inside(restart_folder, results):
        raise CaseError(f"--force: {restart_folder} is inside {results}, which --force would empty; restart "
                        f"into another --output")
    removed = 0
    for entry in results.iterdir():
        if entry.name == LOCK_NAME:
            continue
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
            removed += 1
        except OSError as exc:
            raise CaseError(f"--force: cannot remove {entry} ({_describe_os_error(exc)})") from None
    return [f"fsi: --force: emptied {results} ({removed} entries of the previous run)"]


def _inside(path: Path, folder: Path) -> bool:
    try:
        Path(path).resolve().relative_to(Path(folder).resolve())
        return True
    except ValueError:
        return False


def history_extent(results: Path) -> tuple[int, float]:
    """(rows, last time) of `<results>/history.h5`; (0, 0.0) when it is missing or unreadable."""
    try:
        import h5py

        with h5py.File(Path(results) / "history.h5", "r") as h:
            lengths = []
            h.visititems(lambda name, obj: lengths.append(obj.shape[0]) if isinstance(obj, h5py.Dataset)
                         and not name.startswith("static/") else None)      # static/: written once, not rows
            rows = min(lengths) if "time" in h else 0          # a row cut short by a failure does not count
            return rows, float(h["time"][rows - 1]) if rows else 0.0
    except Exception:  # noqa: BLE001 - any state of the file: nothing to report from it
        return 0, 0.0

"""Read a results folder (docs/design.md §5) into plain arrays: the pluck-test record."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class PluckRecord:
    """time_s: (n,) time at the end of each step [s]; displacement_m: probe -> (n, 3) total displacement
    from the undeformed geometry [m]; loads_n: load -> (n, 3) applied external force [N];
    interface_force_n: (n, 3) fluid force on the structure [N] or None; case: resolved case (dict);
    vacuum_modes: modes.json content or None; summary: summary.json content or {}."""

    folder: Path
    time_s: np.ndarray
    displacement_m: dict
    loads_n: dict
    interface_force_n: np.ndarray | None = None
    case: dict = field(default_factory=dict)
    vacuum_modes: dict | None = None
    summary: dict = field(default_factory=dict)

    @property
    def outer_diameter_m(self) -> float | None:
        """structure.section.outer_diameter from case.yaml, or None."""
        section = (self.case.get("structure") or {}).get("section") or {}
        value = section.get("outer_diameter")
        return float(value) if value else None

    @property
    def fluid_solver(self) -> str:
        return str((self.case.get("fluid") or {}).get("solver", "unknown"))

    @property
    def case_name(self) -> str:
        return str(self.case.get("case", self.folder.name))


class NothingToAnalyse(ValueError):
    """A results folder without probe displacements (e.g. a flow-only run)."""


def read_results(folder) -> PluckRecord:
    """Load history.h5 (required), case.yaml, summary.json and modes.json (optional) from `folder`."""
    import h5py
    import yaml

    folder = Path(folder)
    history = folder / "history.h5"
    if not history.is_file():
        raise FileNotFoundError(f"{history}: no history.h5 in the results folder")
    try:
        h5 = h5py.File(history, "r")
    except OSError as exc:                       # not an HDF5 file, or damaged
        raise OSError(None, f"cannot be read as HDF5 ({exc})", str(history)) from None
    with h5:
        if "time" not in h5:
            raise ValueError(f"{history}: no /time dataset")
        time_s = np.asarray(h5["time"][...], dtype=float).ravel()
        n = time_s.size
        probes = {}
        for name, group in (h5["probes"].items() if "probes" in h5 else []):
            if "displacement" in group:
                probes[name] = np.asarray(group["displacement"][...], dtype=float).reshape(-1, 3)[:n]
        loads = {name: np.asarray(ds[...], dtype=float).reshape(-1, 3)[:n]
                 for name, ds in (h5["loads"].items() if "loads" in h5 else [])}
        force = (np.asarray(h5["interface/force_total"][...], dtype=float).reshape(-1, 3)[:n]
                 if "interface/force_total" in h5 else None)
    # a crashed run may leave datasets one row apart (the step in progress): keep the common rows
    rows = min([n] + [v.shape[0] for v in probes.values()] + [v.shape[0] for v in loads.values()])
    if not probes:
        raise NothingToAnalyse(f"{history}: no /probes/<name>/displacement datasets")
    # a failed run (NaN in a process) may end with non-finite rows: analyse what came before
    finite = np.isfinite(time_s[:rows])
    for v in list(probes.values()) + list(loads.values()):
        finite &= np.all(np.isfinite(v[:rows]), axis=1)
    if not finite.all():
        rows = int(np.argmin(finite))
    case = yaml.safe_load((folder / "case.yaml").read_text()) if (folder / "case.yaml").is_file() else {}
    summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").is_file() else {}
    modes = json.loads((folder / "modes.json").read_text()) if (folder / "modes.json").is_file() else None
    return PluckRecord(folder, time_s[:rows], {k: v[:rows] for k, v in probes.items()},
                       {k: v[:rows] for k, v in loads.items()}, None if force is None else force[:rows],
                       case or {}, modes, summary)

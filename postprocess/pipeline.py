"""`run(results_dir, compare=None)`: analyse a results folder and write its pluck-test outputs."""
from __future__ import annotations

import json
from pathlib import Path

from .analysis import analyse
from .plots import plot_displacement, plot_frf
from .report import frequencies_document, frequency_table, load_modes, load_wet_modes


def compare_modes(compare) -> list | None:
    """Structure-level modes of a second results folder (e.g. the strip-theory run): from its
    frequencies.json when it has been post-processed, else analysed now (nothing is written there)."""
    if compare is None:
        return None
    compare = Path(compare)
    if (compare / "frequencies.json").is_file():
        return load_modes(compare)
    return analyse(compare).modes


def run(results_dir, compare=None, method: str = "era", band_hz: float | None = None, wet=None) -> dict:
    """Write frequencies.json, frequencies.md, frf.png and displacement.png into `results_dir`.

    compare: a second results folder whose frequencies fill the table's strip-theory column.
    wet: wet_modes.json of `fsi modes --wet` (file or folder) for the wet eigen-analysis column, or a list
    of them (a column group each); default: the one in `results_dir`, if any.
    Returns the frequencies.json content plus "table" (text, for the CLI) and "files" (paths written).
    """
    folder = Path(results_dir)
    analysis = analyse(folder, method=method, band_hz=band_hz)
    cmp = compare_modes(compare)
    sources = wet if isinstance(wet, (list, tuple)) else [wet if wet is not None else folder]
    wet_list = [w for w in (load_wet_modes(source) for source in sources) if w is not None]
    wet_modes = wet_list[0] if len(wet_list) == 1 else (wet_list or None)
    doc = frequencies_document(analysis)
    if compare is not None:
        doc["compare"] = {"folder": str(compare), "frequencies_hz": [m["frequency_hz"] for m in cmp]}
    if wet_list:
        doc["wet_modes_hz"] = wet_list[0]["frequencies_hz"]
        doc["wet_modes"] = [{"fluid": w.get("fluid", {}).get("solver"), "frequencies_hz": w["frequencies_hz"]}
                            for w in wet_list]
    files = {"frequencies.json": folder / "frequencies.json", "frequencies.md": folder / "frequencies.md",
             "frf.png": folder / "frf.png", "displacement.png": folder / "displacement.png"}
    files["frequencies.json"].write_text(json.dumps(doc, indent=2, ensure_ascii=False))
    files["frequencies.md"].write_text(frequency_table(analysis, cmp, markdown=True, wet=wet_modes))
    plot_frf(analysis, files["frf.png"])
    plot_displacement(analysis, files["displacement.png"])
    result = dict(doc)
    result["table"] = frequency_table(analysis, cmp, wet=wet_modes)
    result["files"] = {k: str(v) for k, v in files.items()}
    return result


def table(results_dir, compare=None) -> str:
    """The frequency table of a results folder as text (analyses it; writes nothing)."""
    return frequency_table(analyse(results_dir), compare_modes(compare))

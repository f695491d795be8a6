"""fsi-cosim's Python API: load a case, override keys, run it, read the results (README "Python API").

    import fsi_cosim
    case = fsi_cosim.load_case("cases/verification/cantilever_strip_theory.yaml", {"time.end": 2.0})
    results = fsi_cosim.run(case, "results/cantilever")       # the MPMD run of `fsi run`
    t = results.history("time")                                # [s]
    tip = results.history("probes/tip/displacement")           # (n, 3) [m], with results.units(...)
    print(results.frequency_table())                           # `fsi postprocess`: writes frequencies.json, plots
    vacuum = fsi_cosim.modes(case, "results/cantilever_modes")  # modes.json content
    wet = fsi_cosim.wet_modes(case, "results/cantilever_modes")  # `fsi modes --wet`, in this process
    print(wet.frequencies_hz, wet.frequency_ratio)

A thin layer over the command line's code (coupler/cli.py): a run here is exactly `fsi run`, with the same
results folder. `run(..., in_process=True)` runs every role in this Python process instead, without MPI
processes, where every solver allows it (one rank each); it writes case.yaml, history.h5, summary.json and
the solvers' own files. Mistakes raise `CaseError` (the message names file, line and key); a failed run
raises `RunFailed`.
"""
from __future__ import annotations

import io
import json
import time
from contextlib import nullcontext, redirect_stdout
from pathlib import Path

import numpy as np

from coupler.case import Case, CaseError, load_case as _load_case

__all__ = ["Case", "CaseError", "Results", "RunFailed", "load_case", "modes", "run", "wet_modes", "with_overrides"]


class RunFailed(RuntimeError):
    """The run did not complete; `results` is its folder (summary.json says what failed where)."""

    def __init__(self, message: str, results: Path, exit_code: int):
        super().__init__(message)
        self.results, self.exit_code = results, exit_code


def _override_strings(overrides) -> list[str]:
    if isinstance(overrides, dict):
        return [f"{key}={json.dumps(value)}" for key, value in overrides.items()]
    return list(overrides or ())


def load_case(path, overrides=None) -> Case:
    """Read and validate a case file; `overrides`: {"time.end": 2.0, ...} or ["time.end=2.0", ...]."""
    return _load_case(path, _override_strings(overrides))


def with_overrides(case: Case, overrides) -> Case:
    """The case reloaded with more overrides (later ones win)."""
    return load_case(case.path, _override_strings(case.overrides) + _override_strings(overrides))


class Results:
    """A results folder (DESIGN §5 layout) as Python objects."""

    def __init__(self, folder):
        self.folder = Path(folder)

    @property
    def summary(self) -> dict:
        return json.loads((self.folder / "summary.json").read_text())

    def _history(self):
        import h5py

        return h5py.File(self.folder / "history.h5", "r")

    def keys(self) -> list[str]:
        """Every dataset of history.h5 ("time", "probes/tip/displacement", ...)."""
        names = []
        with self._history() as h:
            h.visititems(lambda name, obj: names.append(name) if hasattr(obj, "shape") else None)
        return names

    def history(self, key: str) -> np.ndarray:
        """One dataset of history.h5 (one row per step; static/... ones once)."""
        with self._history() as h:
            return h[key][...]

    def units(self, key: str) -> str:
        with self._history() as h:
            return str(h[key].attrs["units"])

    def frequencies(self, compare=None) -> dict:
        """The pluck-test analysis (`fsi postprocess`): writes frequencies.json/.md and the plots, returns
        the frequencies.json content plus "table" (text)."""
        import postprocess

        return postprocess.run(self.folder, compare=compare)

    def frequency_table(self, compare=None) -> str:
        return self.frequencies(compare)["table"]


def run(case: Case, output=None, in_process: bool = False, quiet: bool = False, force: bool = False) -> Results:
    """Run `case` into `output` (default: the case's output.dir) and return its Results.

    in_process: every role in this process, no MPI processes (each solver on one rank); else the MPMD run
    of `fsi run`. quiet: no progress output. force: `fsi run --force` (a folder holding another run's
    results is started clean instead of refused)."""
    results = case.results_dir(output)
    if in_process:
        return _run_in_process(case, results)
    from coupler import cli

    args = ["run", str(case.path), "--output", str(results)] + (["--force"] if force else [])
    for text in _override_strings(case.overrides):
        args += ["--set", text]
    with redirect_stdout(io.StringIO()) if quiet else nullcontext():
        code = cli.main(args)
    if code != 0:
        summary = Results(results).summary if (results / "summary.json").exists() else {}
        raise RunFailed(f"{case['case']}: {summary.get('error') or f'fsi run exited with {code}'}", results, code)
    return Results(results)


def _run_in_process(case: Case, results: Path) -> Results:
    from coupler import cli, registry
    from coupler.history import History
    from coupler.runner import history_row, prepare_results, write_json_atomic
    from coupler.scheme import CouplingScheme
    from coupler.solver_api import SolverContext

    for role in ("fluid", "structure"):
        if case[role].get("ranks", 1) != 1:
            raise CaseError(f"{case.path}: {role}.ranks: in_process=True runs every solver on one rank, "
                            f"the case asks for {case[role]['ranks']} (use the MPMD run)")
    prepare_results(case, results)
    t0 = time.monotonic()
    context = SolverContext(case.data, case.dir, results)
    structure = registry.solver_factory("structure", case["structure"]["solver"])(context)
    fluid = registry.solver_factory("fluid", case["fluid"]["solver"])(context)
    kinematics0 = structure.initial_kinematics()
    fluid.initialize(structure.interface(), kinematics0)
    scheme = CouplingScheme(case["coupling"])
    scheme.initialize(kinematics0)
    names = [m.data for m in scheme.measures]
    dt = case["time"]["dt"]
    steps = int(round(case["time"]["end"] / dt))
    history, step_results = History(results / "history.h5"), []
    try:
        for step in range(1, steps + 1):
            result = scheme.advance(fluid, structure, step, (step - 1) * dt, dt)
            records = {**fluid.commit(), **structure.commit()}
            history.append(history_row(step, dt, result, names, records))
            step_results.append(result)
    finally:
        history.close()
    its = np.array([r.iterations for r in step_results] or [0])
    write_json_atomic(results / "summary.json", {
        "case": case["case"], "status": "completed", "error": None, "steps": steps, "time_end": steps * dt,
        "wall_time_s": round(time.monotonic() - t0, 3), "in_process": True,
        "coupling": {"scheme": case["coupling"]["scheme"], "acceleration": case["coupling"]["acceleration"]["method"],
                     "iterations_mean": float(its.mean()), "iterations_max": int(its.max()),
                     "nonconverged_steps": sum(not r.converged for r in step_results)},
        "fluid": fluid.finalize("completed"), "structure": structure.finalize("completed")})
    cli.write_convergence_plot(results)
    return Results(results)


def modes(case: Case, output=None) -> dict:
    """Vacuum modes of the structure (`fsi modes`): writes modes.json, modes.vtu, modes.pvd, modes.png and
    returns the modes.json content."""
    from coupler.solver_api import SolverContext
    from structure_solver.timoshenko.modes import run_modes

    if case["structure"]["solver"] != "timoshenko":
        raise CaseError(f"{case.path}: structure.solver: modes need the timoshenko solver, the case has "
                        f"{case['structure']['solver']!r}")
    out = case.results_dir(output)
    with redirect_stdout(io.StringIO()):
        return run_modes(SolverContext(case.data, case.dir, out), out)


def wet_modes(case: Case, output=None, quiet: bool = True):
    """Wet modes with the case's fluid (`fsi modes --wet`, docs/wet_modes.md), both solvers in this process:
    writes wet_modes.json, wet_modes.vtu, wet_modes.png into `output` (the case's output.dir if None) and
    returns the `coupler.wet_modes.WetModes` result (frequencies, ratios, pairing, `summary()`)."""
    from coupler.case import CaseInputError
    from coupler.wet_modes import run_wet_modes

    try:
        return run_wet_modes(case, case.results_dir(output), log=(lambda line: None) if quiet else print)
    except CaseInputError as exc:
        raise case.input_error(exc) from None


"""The coupler's side of `fsi modes --wet` as an MPMD job (`python -m coupler CASE --wet-modes`).

Same processes and intercommunicators as a coupled run; instead of the time loop the coupler drives
`coupler.wet_modes.compute_wet_modes` through two proxies. Messages (coupler -> solver, reply):
fluid `added_mass` {accelerations (m, n, 6)} -> `added_mass_loads` {loads (m, n, 6)};
structure `wet_start` {subspace} -> `wet_basis`; `wet_step` {loads, count} -> `wet_ritz`.
Writes wet_modes.json / .vtu / .png into the results folder; any failure stops every process (as a run).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from coupler.runner import (EXIT_FAILED, EXIT_INPUT, EXIT_OK, ParticipantFailed, Postbox, RemoteSolver,
                            exchange_interface)
from coupler.wet_modes import WetModesNotConverged, WetModesSettings, check_wet_modes_case, compute_wet_modes
from coupler.wet_modes_output import format_table, write_wet_modes


def run_wet_modes_job(case, results: Path, conn) -> int:
    postbox = Postbox(conn.channels)
    fluid = RemoteSolver(postbox, "fluid", print)
    structure = RemoteSolver(postbox, "structure", print)
    t0 = time.monotonic()
    try:
        check_wet_modes_case(case)
        interface, _, _, _ = exchange_interface(postbox, fluid, structure)
        print(f"wet modes: interface of {interface.n_nodes} nodes; fluid {case['fluid']['solver']} on "
              f"{conn.sizes['fluid']} rank(s)", flush=True)
        result = compute_wet_modes(fluid, structure, WetModesSettings.from_case(case.data),
                                   log=lambda line: print(line, flush=True), fluid_name=case["fluid"]["solver"])
        result.fluid["ranks"] = conn.sizes["fluid"]
        fluid.finish("completed")
        structure.finish("completed")
        summary = write_wet_modes(results, result, interface)
    except Exception as exc:  # noqa: BLE001 - report, stop everybody, never hang
        from coupler.case import CaseError

        input_error = isinstance(exc, CaseError) or getattr(exc, "input_error", False)
        if isinstance(exc, (ParticipantFailed, WetModesNotConverged, CaseError)):
            reason = str(exc)
        else:
            reason = f"coupler: {type(exc).__name__}: {exc}"
        print(f"fsi: wet modes failed: {reason}", file=sys.stderr, flush=True)
        if not postbox.stop_all(reason, case["coupling"]["stop_timeout_s"]):
            conn.world.Abort(EXIT_INPUT if input_error else EXIT_FAILED)
        return EXIT_INPUT if input_error else EXIT_FAILED
    print(format_table(summary), flush=True)
    print(f"wet modes: wall time {time.monotonic() - t0:.1f} s; files in {results}", flush=True)
    return EXIT_OK

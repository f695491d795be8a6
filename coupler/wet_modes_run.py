"""The coupler's side of `fsi modes --wet` as an MPMD job (`python -m coupler CASE --wet-modes`).

Same processes and intercommunicators as a coupled run; instead of the time loop the coupler drives
`coupler.wet_modes.compute_wet_modes` through two proxies. Messages (coupler -> solver, reply):
fluid `added_mass` {accelerations (m, n, 6)} -> `added_mass_loads` {loads (m, n, 6)};
structure `wet_start` {subspace} -> `wet_basis`; `wet_step` {loads, count} -> `wet_ritz`.
Writes wet_modes.json / .vtu / .png into the results folder; any failure stops every process (as a run).
A stop signal (SIGINT, SIGTERM, SIGHUP; `fsi` forwards them here) ends the wait for the next reply: every
process is told to stop within the budget of an interrupted run (coupler/runner.py), nothing is written,
and the coupler says after how many subspace iterations (`fsi` exits with 128 + N).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path


from coupler.runner import (EXIT_FAILED, EXIT_INPUT, EXIT_OK, STOP_BUDGET_S, STOP_SIGNAL, Interrupted,
                            ParticipantFailed, Postbox, RemoteSolver, exchange_interface)
from coupler.wet_modes import WetModesNotConverged, WetModesSettings, check_wet_modes_case, compute_wet_modes
from coupler.wet_modes_output import format_table, write_wet_modes


class WetModesProxy(RemoteSolver):
    """A solver group of the wet-modes job: a stop signal ends any wait for its replies."""

    def _reply(self, kind, **wait):
        return super()._reply(kind, **{"interruptible": True, **wait})


def run_wet_modes_job(case, results: Path, conn) -> int:
    postbox = Postbox(conn.channels)
    fluid = WetModesProxy(postbox, "fluid", print)
    structure = WetModesProxy(postbox, "structure", print)
    t0 = time.monotonic()
    iterations = [0]

    def log(line):
        iterations[0] += line.startswith("wet modes: iteration")
        print(line, flush=True)

    try:
        check_wet_modes_case(case)
        interface, _, _, _ = exchange_interface(postbox, fluid, structure)
        if STOP_SIGNAL[0] is not None:
            raise Interrupted(STOP_SIGNAL[0])
        print(f"wet modes: interface of {interface.n_nodes} nodes; fluid {case['fluid']['solver']} on "
              f"{conn.sizes['fluid']} rank(s)", flush=True)
        result = compute_wet_modes(fluid, structure, WetModesSettings.from_case(case.data), log=log,
                                   fluid_name=case["fluid"]["solver"])
        result.fluid["ranks"] = conn.sizes["fluid"]
        fluid.finish("completed")
        structure.finish("completed")
        summary = write_wet_modes(results, result, interface)
    except Interrupted as exc:
        interrupted_at = time.monotonic()
        reason = f"wet modes interrupted by {exc.signame} after {iterations[0]} subspace iterations"
        print(f"fsi: {reason}", file=sys.stderr, flush=True)
        budget = interrupted_at + STOP_BUDGET_S - time.monotonic()
        if not postbox.stop_all(reason, max(0.2, min(case["coupling"]["stop_timeout_s"], budget))):
            conn.world.Abort(EXIT_FAILED)
        return EXIT_FAILED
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

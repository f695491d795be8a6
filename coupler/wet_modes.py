"""`fsi modes --wet`: the structure's natural modes in the case's fluid (docs/wet_modes.md).

The coupler drives a subspace iteration between the two solvers, over the same interface as a coupled run:
the structure proposes basis shapes (vacuum modes first), the fluid answers with its added-mass loads for
those shapes taken as accelerations from rest, the structure does the Rayleigh-Ritz and improves the basis.
It stops when the `wet_modes.modes` lowest frequencies change by less than `wet_modes.tolerance` (relative)
between two iterations -- on the first pass, between the Ritz values of the whole basis and of its leading
(modes + subspace) / 2 vectors -- or fails after `wet_modes.max_iterations`.

`compute_wet_modes(fluid, structure, settings)` works on anything with the solver-API methods
(`added_mass_loads`, `wet_modes_start`, `wet_modes_step`): the solver objects themselves (in-process, see
`coupler.api.wet_modes`) or the coupler's MPI proxies of the solver groups (`python -m coupler --wet-modes`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from coupler.solver_api import MODE_DIRECTIONS


class WetModesNotConverged(RuntimeError):
    """The frequencies still changed by more than the tolerance after max_iterations."""


@dataclass
class WetModesSettings:
    """The case's `wet_modes` section (defaults: coupler/schema.py)."""

    modes: int                      # wet modes reported
    subspace: int                   # basis size m (0: modes + 8, at most the structure's DOFs)
    tolerance: float                # relative change of every reported frequency between iterations
    max_iterations: int             # subspace iterations (each: m fluid solves)

    @classmethod
    def from_case(cls, case) -> "WetModesSettings":
        """From a resolved case (defaults filled in); `modes` falls back to structure.modes, else 12."""
        section = case["wet_modes"]
        modes = section.get("modes") or case["structure"].get("modes") or 12
        return cls(modes=int(modes), subspace=int(section["subspace"]), tolerance=float(section["tolerance"]),
                   max_iterations=int(section["max_iterations"]))

    @property
    def subspace_size(self) -> int:
        return self.subspace if self.subspace > 0 else self.modes + 8


@dataclass
class WetModes:
    """Result of the analysis; `summary()` is the wet_modes.json content."""

    frequencies_hz: np.ndarray           # (k,) ascending
    shapes: np.ndarray                   # (k, n, 6) interface shapes (mass-normalised)
    dominant_direction: list
    vacuum_mode: np.ndarray              # (k,) 1-based
    vacuum_share: np.ndarray             # (k,)
    vacuum_frequencies_hz: np.ndarray    # (m,)
    modal_added_mass: np.ndarray         # (m, m) in the vacuum modes (first iteration)
    iterations: list = field(default_factory=list)    # per iteration: frequencies (k,)
    fluid: dict = field(default_factory=dict)
    method: str = ""
    asymmetry: float = 0.0

    @property
    def frequency_ratio(self) -> np.ndarray:
        return self.frequencies_hz / self.vacuum_frequencies_hz[self.vacuum_mode - 1]

    def summary(self) -> dict:
        ratio = self.frequency_ratio
        return {
            "frequencies_hz": [float(f) for f in self.frequencies_hz],
            "modes": [{"frequency_hz": float(self.frequencies_hz[i]),
                       "dominant_direction": str(self.dominant_direction[i]),
                       "vacuum_mode": int(self.vacuum_mode[i]),
                       "vacuum_share": float(self.vacuum_share[i]),
                       "frequency_ratio": float(ratio[i])} for i in range(self.frequencies_hz.size)],
            "vacuum_frequencies_hz": [float(f) for f in self.vacuum_frequencies_hz],
            "method": self.method,
            "modal_added_mass": [[float(v) for v in row] for row in self.modal_added_mass],
            "modal_added_mass_note": "Phi^T M_a Phi over the first vacuum modes Phi, mass-normalised "
                                     "(Phi^T M Phi = I): each entry is a fraction of the modal mass [1]",
            "subspace_iterations": len(self.iterations),
            "iteration_frequencies_hz": [[float(f) for f in it] for it in self.iterations],
            "added_mass_asymmetry": self.asymmetry,
            "fluid": self.fluid,
        }


def compute_wet_modes(fluid, structure, settings: WetModesSettings, log=print, fluid_name: str = "") -> WetModes:
    """Run the subspace iteration (module docstring); `log(line)` gets one line per iteration."""
    start = structure.wet_modes_start(settings.subspace_size)
    basis = np.asarray(start["basis"], dtype=float)
    vacuum = np.asarray(start["vacuum_frequencies_hz"], dtype=float)
    count = int(min(settings.modes, basis.shape[0]))
    wall0 = time.perf_counter()
    fluid_time = 0.0
    history, first_added_mass, previous, result = [], None, None, None
    for iteration in range(1, settings.max_iterations + 1):
        t0 = time.perf_counter()
        loads = np.asarray(fluid.added_mass_loads(basis), dtype=float).reshape(basis.shape)
        fluid_time += time.perf_counter() - t0
        if not np.all(np.isfinite(loads)):
            raise FloatingPointError("wet modes: the fluid's added-mass loads are not finite")
        result = structure.wet_modes_step(loads, count)
        frequencies = np.asarray(result["frequencies_hz"], dtype=float)
        if first_added_mass is None:
            first_added_mass = np.asarray(result["modal_added_mass"], dtype=float)
        history.append(frequencies)
        if previous is None:      # the first pass: compare with the Ritz values of the basis's leading part
            nested = np.asarray(result.get("nested_frequencies_hz", np.full_like(frequencies, np.inf)), float)
            change, against = float(np.max(np.abs(nested - frequencies) / frequencies)), "a smaller basis"
        else:
            change, against = float(np.max(np.abs(frequencies - previous) / frequencies)), "the last iteration"
        log(f"wet modes: iteration {iteration}: {basis.shape[0]} fluid solves, f_1..f_{count} = "
            f"{frequencies[0]:.5g} .. {frequencies[-1]:.5g} Hz, max relative change {change:.2e} against "
            f"{against}")
        if change <= settings.tolerance:
            break
        previous = frequencies
        basis = np.asarray(result["basis"], dtype=float)
    else:
        raise WetModesNotConverged(
            f"wet modes: the frequencies still changed by {change:.2e} (> wet_modes.tolerance "
            f"{settings.tolerance:g}) after wet_modes.max_iterations = {settings.max_iterations} iterations")
    stats = dict(fluid.added_mass_statistics() or {})
    stats.setdefault("solves", len(history) * basis.shape[0])
    stats["wall_time_s"] = round(fluid_time, 3)
    stats["solver"] = fluid_name
    stats["total_wall_time_s"] = round(time.perf_counter() - wall0, 3)
    return WetModes(
        frequencies_hz=np.asarray(result["frequencies_hz"], dtype=float),
        shapes=np.asarray(result["shapes"], dtype=float),
        dominant_direction=[MODE_DIRECTIONS[int(i)] for i in np.asarray(result["direction"]).ravel()],
        vacuum_mode=np.asarray(result["vacuum_mode"], dtype=np.int64),
        vacuum_share=np.asarray(result["vacuum_share"], dtype=float),
        vacuum_frequencies_hz=vacuum, modal_added_mass=first_added_mass, iterations=history, fluid=stats,
        method=(f"subspace iteration on {basis.shape[0]} vectors from the vacuum modes with the "
                f"{fluid_name or 'fluid'}'s added-mass operator; Rayleigh-Ritz per iteration"),
        asymmetry=float(result.get("added_mass_asymmetry", 0.0)))


def check_wet_modes_case(case) -> None:
    """Input errors of `fsi modes --wet` that the registry can tell before anything runs (exit 2)."""
    from coupler.case import CaseInputError
    from coupler.registry import solver_class

    if case["structure"]["solver"] == "none":
        raise CaseInputError("`fsi modes --wet` needs a structure (structure.solver is 'none')",
                             ("structure", "solver"))
    structure = solver_class("structure", case["structure"]["solver"])
    if structure is not None and not structure.supports_wet_modes():
        raise CaseInputError(f"the structure solver {case['structure']['solver']!r} has no modal analysis "
                             f"(`fsi modes --wet` needs timoshenko or oscillator)", ("structure", "solver"))
    fluid = solver_class("fluid", case["fluid"]["solver"])
    if fluid is not None and not fluid.supports_added_mass():
        raise CaseInputError(f"the fluid solver {case['fluid']['solver']!r} has no added-mass operator, so "
                             f"`fsi modes --wet` cannot use it", ("fluid", "solver"))


def run_wet_modes(case, output=None, log=print) -> WetModes:
    """Wet modes of a loaded case (`coupler.case.load_case`) with both solvers in this process (no MPI
    job; a Navier-Stokes fluid runs serially). Writes the files of `fsi modes --wet` into `output` (if
    given) and returns the result."""
    from coupler.registry import solver_factory
    from coupler.solver_api import SolverContext

    check_wet_modes_case(case)
    context = SolverContext(case.data, case.dir, None)
    structure = solver_factory("structure", case["structure"]["solver"])(context)
    fluid = solver_factory("fluid", case["fluid"]["solver"])(context)
    interface = structure.interface()
    fluid.initialize(interface, np.asarray(structure.initial_kinematics(), dtype=float).reshape(-1, 12))
    result = compute_wet_modes(fluid, structure, WetModesSettings.from_case(case.data), log,
                               fluid_name=case["fluid"]["solver"])
    if output is not None:
        from coupler.wet_modes_output import write_wet_modes

        write_wet_modes(output, result, interface)
    return result

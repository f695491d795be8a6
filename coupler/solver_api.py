"""The interface every solver implements to take part in a coupled run.

A solver is a plain Python object; `coupler.participant.run` wraps it into an MPI participant.
Tests use the same objects directly, without MPI.

Interface data (docs/design.md §2), all SI, global axes, one row per interface node (the structure's beam nodes):

* kinematics, shape (n, 12): displacement [m] (0:3), rotation vector [rad] (3:6),
  velocity [m/s] (6:9), angular velocity [rad/s] (9:12);
* loads, shape (n, 6): force [N] (0:3) and moment [N m] (3:6) exerted by the fluid on the structure.

A solver iteration must be a pure function of (state saved by `begin_step`, input): `solve` may be called
several times per step (coupling iterations); only `commit` makes the step's result the new state.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

KINEMATICS_WIDTH = 12
LOADS_WIDTH = 6

#: name -> column slice of the kinematics array
KINEMATICS_FIELDS = {
    "displacement": slice(0, 3),
    "rotation": slice(3, 6),
    "velocity": slice(6, 9),
    "angular_velocity": slice(9, 12),
}
#: name -> column slice of the loads array
LOADS_FIELDS = {"force": slice(0, 3), "moment": slice(3, 6)}
#: a mode's dominant direction, sent as its index in this tuple (arrays travel as numbers)
MODE_DIRECTIONS = ("x", "y", "z", "torsion")


@dataclass
class InterfaceDescription:
    """What the structure tells the fluid about the interface at start-up.

    coordinates: (n, 3) undeformed node positions [m]
    node_ids: (n,) integer ids of the beam nodes
    tributary_lengths: (n,) length of beam carried by each node [m] (strip theory, added mass per node)
    outer_diameters: (n,) outer diameter including coating [m]
    elements: (e, 2) node-index pairs (rows into the arrays above) of the beam elements; lets the fluid
        build a tube surface and interpolate along elements
    mass_per_length: (n,) structural mass per length at the node incl. contents and coating [kg/m]
        (informative: analytic checks, reports)
    extra: free-form JSON-able metadata (e.g. cross-section outline parameters)
    """

    coordinates: np.ndarray
    node_ids: np.ndarray
    tributary_lengths: np.ndarray
    outer_diameters: np.ndarray
    elements: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    mass_per_length: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(self.coordinates.shape[0])

    @classmethod
    def empty(cls) -> "InterfaceDescription":
        return cls(np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))

    # -- transport -------------------------------------------------------------------------------------
    def to_arrays(self) -> tuple[dict, dict[str, np.ndarray]]:
        arrays = {
            "coordinates": np.ascontiguousarray(self.coordinates, dtype=np.float64),
            "node_ids": np.ascontiguousarray(self.node_ids, dtype=np.int64),
            "tributary_lengths": np.ascontiguousarray(self.tributary_lengths, dtype=np.float64),
            "outer_diameters": np.ascontiguousarray(self.outer_diameters, dtype=np.float64),
            "elements": np.ascontiguousarray(self.elements, dtype=np.int64).reshape(-1, 2),
        }
        if self.mass_per_length is not None:
            arrays["mass_per_length"] = np.ascontiguousarray(self.mass_per_length, dtype=np.float64)
        return {"extra": self.extra}, arrays

    @classmethod
    def from_arrays(cls, header: dict, arrays: dict[str, np.ndarray]) -> "InterfaceDescription":
        return cls(
            coordinates=arrays["coordinates"].reshape(-1, 3),
            node_ids=arrays["node_ids"],
            tributary_lengths=arrays["tributary_lengths"],
            outer_diameters=arrays["outer_diameters"],
            elements=arrays["elements"].reshape(-1, 2),
            mass_per_length=arrays.get("mass_per_length"),
            extra=dict(header.get("extra", {})),
        )


class RestartUnsupported(NotImplementedError):
    """The solver cannot write or read checkpoints (an input error when a case asks for them)."""


class AddedMassUnsupported(NotImplementedError):
    """The fluid has no added-mass operator, or the structure no wet modal analysis (an input error of
    `fsi modes --wet`)."""


class StepSolver(abc.ABC):
    """Common life cycle of both roles."""

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The committed state (after `commit`) as plain arrays, for `checkpoints/` and `fsi run --restart`.
        A parallel solver returns this rank's part. Together with the case it must determine the rest of the
        run exactly: a restarted run continues to the same result as the uninterrupted one. Called between
        steps only: every `output.checkpoint_interval` steps, and, in runs with checkpoints, before every
        `begin_step` (kept in memory for the final checkpoint of a run stopped by a signal mid-step)."""
        raise RestartUnsupported(f"{type(self).__name__} cannot write checkpoints")

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        """Continue from the output of `checkpoint()` (same rank)."""
        raise RestartUnsupported(f"{type(self).__name__} cannot restart from checkpoints")

    @classmethod
    def supports_restart(cls) -> bool:
        return cls.checkpoint is not StepSolver.checkpoint and cls.restart is not StepSolver.restart

    def begin_step(self, t: float, dt: float) -> None:
        """Start the step t -> t + dt [s]; save the state every `solve` of this step starts from."""

    @abc.abstractmethod
    def commit(self) -> dict[str, np.ndarray]:
        """Accept the last `solve` as the state at t + dt.

        Returns the rows this solver contributes to `history.h5` for this step: a mapping from dataset path
        (e.g. ``"probes/tip/displacement"``) to a small array (one row). Only the root rank's rows are kept.
        """

    def finalize(self, status: str) -> dict:
        """End of run (`status` is "completed" or "failed"); returns JSON-able summary entries."""
        return {}


class Stateless:
    """Mixin for solvers with nothing to carry between steps: nothing to commit or to checkpoint."""

    def commit(self) -> dict[str, np.ndarray]:
        return {}

    def checkpoint(self) -> dict[str, np.ndarray]:
        return {}

    def restart(self, arrays: dict[str, np.ndarray]) -> None:
        pass


class StructureSolver(StepSolver):
    """Receives loads, returns kinematics."""

    @abc.abstractmethod
    def interface(self) -> InterfaceDescription:
        """The interface nodes (called once, before the first step)."""

    @abc.abstractmethod
    def initial_kinematics(self) -> np.ndarray:
        """(n, 12) kinematics at t = 0 (e.g. the static state)."""

    @abc.abstractmethod
    def solve(self, loads: np.ndarray) -> np.ndarray:
        """(n, 6) fluid loads at t + dt -> (n, 12) kinematics at t + dt, from the saved state."""

    # -- wet modal analysis (optional; docs/wet_modes.md) ------------------------------------------------
    def wet_modes_start(self, subspace: int) -> dict[str, np.ndarray]:
        """Start the subspace iteration of the wet eigenproblem K x = w^2 (M + M_a) x on the first
        `subspace` vacuum modes. Returns {"basis": (m, n, 6) interface shapes of the basis vectors
        (node displacement [m] and rotation [rad] per unit modal coordinate: they are sent to the fluid as
        accelerations), "vacuum_frequencies_hz": (m,)}."""
        raise AddedMassUnsupported(f"{type(self).__name__} has no wet modal analysis")

    def wet_modes_step(self, loads: np.ndarray, count: int) -> dict[str, np.ndarray]:
        """One subspace iteration. `loads` (m, n, 6): the fluid's loads for the basis shapes taken as
        accelerations from rest (so loads = -M_a x). Rayleigh-Ritz on the basis, then the basis is improved
        by one inverse iteration. Returns {"frequencies_hz": (count,), "shapes": (count, n, 6),
        "translational_shares": (count, 3), "direction": (count,) index into
        MODE_DIRECTIONS, "vacuum_mode": (count,) 1-based index of the vacuum mode with
        the largest mass-weighted share, "vacuum_share": (count,), "modal_added_mass": (m, m) in the
        current basis (mass-normalised: fractions of the modal mass), "basis": (m, n, 6) the next basis}."""
        raise AddedMassUnsupported(f"{type(self).__name__} has no wet modal analysis")

    @classmethod
    def supports_wet_modes(cls) -> bool:
        return cls.wet_modes_start is not StructureSolver.wet_modes_start

    # -- linearised step response (optional; IQN-ILS with initial_jacobian: added_mass) ----------------
    def linear_response(self, loads: np.ndarray) -> np.ndarray:
        """How the kinematics that `solve` returns in the current step (after `begin_step`) change per
        change of the fluid loads: loads (m, n, 6) [N, N m], m right-hand sides, to kinematics changes
        (m, n, 12). The step's time-discretised compliance, linearised about the saved state; exact for a
        linear structure (then solve(f + df) = solve(f) + linear_response(df))."""
        raise AddedMassUnsupported(f"{type(self).__name__} has no linearised step response")

    @classmethod
    def supports_linear_response(cls) -> bool:
        return cls.linear_response is not StructureSolver.linear_response


class FluidSolver(StepSolver):
    """Receives kinematics, returns loads. In a parallel fluid every rank holds the same object type;
    `solve` gets the full kinematics on every rank and must return the full loads on rank 0 (other ranks
    may return anything of the right shape)."""

    @abc.abstractmethod
    def initialize(self, interface: InterfaceDescription, kinematics: np.ndarray) -> None:
        """Called once with the interface and the structure's initial (n, 12) kinematics."""

    @abc.abstractmethod
    def solve(self, kinematics: np.ndarray) -> np.ndarray:
        """(n, 12) interface kinematics at t + dt -> (n, 6) loads at t + dt, from the saved state."""

    # -- added-mass operator (optional; docs/wet_modes.md) -----------------------------------------------
    def added_mass_loads(self, accelerations: np.ndarray) -> np.ndarray:
        """The fluid's reaction to interface accelerations from rest, in the configuration given to
        `initialize`: accelerations (m, n, 6) -- m right-hand sides, per node linear [m/s^2] and angular
        [rad/s^2] acceleration -- to loads (m, n, 6) [N, N m] on the structure (-M_a a for an added-mass
        matrix M_a). Linear in the accelerations; the same answer on every call. A parallel fluid gets the
        accelerations on every rank and returns the full loads on rank 0."""
        raise AddedMassUnsupported(f"the fluid solver {type(self).__name__} has no added-mass operator")

    def added_mass_statistics(self) -> dict:
        """JSON-able figures of the operator's work so far (e.g. cells, solves, wall_time_s)."""
        return {}

    def acceleration_per_velocity(self) -> float:
        """d a / d v [1/s]: how the current step's time discretisation (after `begin_step`) turns the
        interface velocity at t + dt into the acceleration the fluid reacts to: 1/dt for BDF1,
        (1 + 2 w) / ((1 + w) dt) for variable-step BDF2 (w = dt / dt_prev). With `added_mass_loads` it
        gives the fluid's load Jacobian within a step: d loads = -M_a (d a / d v) d v."""
        raise AddedMassUnsupported(f"the fluid solver {type(self).__name__} does not state its d a / d v")

    @classmethod
    def supports_added_mass(cls) -> bool:
        return cls.added_mass_loads is not FluidSolver.added_mass_loads

    @classmethod
    def supports_acceleration_per_velocity(cls) -> bool:
        return cls.acceleration_per_velocity is not FluidSolver.acceleration_per_velocity


@dataclass
class SolverContext:
    """What a solver factory gets: ``build(context) -> StructureSolver | FluidSolver``.

    case: the whole resolved, validated case (dict; defaults filled in)
    case_dir: folder of the case file (relative paths such as STL files resolve against it)
    results_dir: the run's results folder (solvers write their fields below results_dir/<role>/)
    comm: the role's own MPI communicator (mpi4py), or None when used as a plain library
    on_setup: what `announce_setup` calls (set by the MPI participant; None when used as a plain library)
    """

    case: dict
    case_dir: "object"
    results_dir: "object"
    comm: "object" = None
    on_setup: "object" = None

    def announce_setup(self, what: str) -> None:
        """Say that set-up work starts now, before the next reply (`what`, e.g. "regrid before step 61"): a
        new grid, its operators and solvers, work like the run's first solve. In a coupled run the coupler's
        automatic watchdog then allows that reply the first reply's time instead of 10x the slowest so far
        (coupler/runner.py); every rank may call it (rank 0 tells the coupler)."""
        if self.on_setup is not None:
            self.on_setup(what)

    @property
    def rank(self) -> int:
        return 0 if self.comm is None else self.comm.Get_rank()

    @property
    def size(self) -> int:
        return 1 if self.comm is None else self.comm.Get_size()

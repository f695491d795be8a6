"""PETSc on the fluid communicator and Krylov solvers configured from the case file.

`linear_solvers: {pressure: "-ksp_type cg -pc_type hypre ...", velocity: "..."}` is turned into PETSc
options under the solver's prefix, ``fluid_pressure_`` or ``fluid_velocity_`` (the three velocity
components share one), so every ``-ksp_*``/``-pc_*`` option works, including those PETSc reads at each
solve (``-ksp_converged_reason``, ``-ksp_view``): a solver's options are in PETSc's database only while its
KSP is configured or solves, so two solver instances in one process do not see each other's options.

Precedence: defaults < the case's strings < ``PETSC_OPTIONS`` (and ``~/.petscrc``), where an unprefixed
``-ksp_*``/``-pc_*``/``-mg_*`` option applies to every fluid solver and a prefixed one
(``-fluid_pressure_ksp_monitor``) to that solver. ``-log_view`` (a global option) also works in the case's
strings. The operator is set once; PETSc then reuses the preconditioner (AMG hierarchy) on every later solve
until the matrix changes.
"""
from __future__ import annotations

import logging
import os
import shlex
import time
from contextlib import contextmanager

import numpy as np

log = logging.getLogger(__name__)

DEFAULT_OPTIONS = {
    # CG + geometric multigrid on the cell-centred hierarchy (multigrid.py); grids that cannot be coarsened
    # fall back to GAMG (see uniform_grid.UniformMAC). The gamg keys only matter when pc_type is gamg.
    "pressure": "-ksp_type cg -pc_type mg -pc_gamg_agg_nsmooths 1 -mg_levels_ksp_type chebyshev "
                "-mg_levels_pc_type jacobi -ksp_rtol 1e-10 -ksp_norm_type unpreconditioned",
    # the Helmholtz operator I - (nu/a0) L is diagonally dominant: Jacobi-CG converges in a few iterations
    # atol [m/s, 2-norm]: a component that is identically zero (quasi-2D w) must not iterate on round-off
    "velocity": "-ksp_type cg -pc_type jacobi -ksp_rtol 1e-10 -ksp_atol 1e-12",
}

#: option-name prefixes that PETSC_OPTIONS gives to every fluid solver when written without a solver prefix
SOLVER_OPTION_PREFIXES = ("ksp_", "pc_", "mg_")
#: options of the whole PETSc run that the case's strings may hold (inserted without prefix)
GLOBAL_OPTIONS = ("log_view",)
#: words of the options KSPSolve itself reads (-ksp_view*, -ksp_converged_reason, -ksp_view_eigenvalues,
#: -ksp_plot_eigenvalues, ...): only a solver with one of them puts its options into the database at every
#: solve (~15 us a solve, measured; the 2-level Stokes cylinder takes 31 solves per step); the rest are read once,
#: when the operator is set
SOLVE_TIME_OPTION_WORDS = ("view", "converged", "eigen", "singular", "final_residual", "plot", "monitor")


def environment_options() -> dict:
    """The unprefixed solver options of PETSC_OPTIONS (PETSc itself keeps them unprefixed in its database,
    where a prefixed KSP never looks)."""
    return {k: v for k, v in parse_options(os.environ.get("PETSC_OPTIONS", ""))
            if k.startswith(SOLVER_OPTION_PREFIXES)}


def init_petsc(comm=None):
    """petsc4py.init on the fluid communicator (must run before the first `from petsc4py import PETSc`)."""
    import sys
    import petsc4py
    if "petsc4py.PETSc" not in sys.modules:
        if comm is not None:
            petsc4py.init(args=[], comm=comm)
        else:
            petsc4py.init(args=[])
    from petsc4py import PETSc
    return PETSc


def parse_options(text: str) -> list[tuple[str, str]]:
    """'-ksp_type cg -ksp_rtol 1e-8 -ksp_monitor' -> [('ksp_type','cg'), ('ksp_rtol','1e-8'), ('ksp_monitor','')]."""
    tokens = shlex.split(text or "")
    out, i = [], 0
    while i < len(tokens):
        key = tokens[i]
        if not key.startswith("-") or len(key) < 2:
            raise ValueError(f"PETSc option expected, got {key!r} in {text!r}")
        val = ""
        if i + 1 < len(tokens):
            nxt = tokens[i + 1]
            is_number = True
            try:
                float(nxt)
            except ValueError:
                is_number = False
            if not nxt.startswith("-") or is_number:
                val, i = nxt, i + 1
        out.append((key.lstrip("-"), val))
        i += 1
    return out


def _same_array(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return a.shape == b.shape and np.array_equal(a, b)


class KrylovSolver:
    """A KSP with a prefix, options from the case, and per-solve statistics."""

    def __init__(self, PETSc, comm, name: str, options: str | None, nullspace: bool = False,
                 defaults: str | None = None):
        """defaults: options replacing DEFAULT_OPTIONS[name] (e.g. the composite grid's nonsymmetric
        operators need GMRES); the case's `options` override either."""
        self.PETSc = PETSc
        self.name = name
        self.prefix = f"fluid_{name}_"
        # defaults first, the case's options, then PETSC_OPTIONS' unprefixed ones (module docstring)
        base = DEFAULT_OPTIONS.get(name, "") if defaults is None else defaults
        self.options = dict(parse_options(base) + parse_options(options or ""))
        self.options.update(environment_options())
        global_options = {k: self.options.pop(k) for k in GLOBAL_OPTIONS if k in self.options}
        if global_options:
            database = PETSc.Options()
            for key, val in global_options.items():
                if not database.hasName(key):
                    database.setValue(key, val)
            if "log_view" in global_options:
                PETSc.Log.begin()          # PetscFinalize prints the log when -log_view is in the database
        self._reads_options_at_solve = any(word in key for key in self.options for word in SOLVE_TIME_OPTION_WORDS)
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(self.prefix)
        self.nullspace = PETSc.NullSpace().create(constant=True, comm=comm) if nullspace else None
        self.matrix = None
        self.iterations = 0
        self.residual = 0.0
        self.total_iterations = 0
        self.solves = 0
        self.time_s = 0.0          # wall time inside KSPSolve, for the benchmarks' cost split
        self._work = None
        self.warm_started = False
        self.reused = 0            # solves answered by `reuse` without solving
        self._reusable = None      # (key, solution, (iterations, residual, warm_started)) of the last reuse=True solve

    @property
    def wants_geometric_multigrid(self) -> bool:
        return self.options.get("pc_type") == "mg"

    def set_operator(self, mat, interpolations=None, coarse_operators=None) -> None:
        """interpolations: for `-pc_type mg`, the prolongation matrices finest first (multigrid.py);
        coarse_operators: the matching coarse-level matrices (finest coarse first); without them the coarse
        operators are Galerkin products."""
        if self.nullspace is not None:
            mat.setNullSpace(self.nullspace)
        self.matrix = mat
        self.ksp.setOperators(mat)
        if self.wants_geometric_multigrid:
            if not interpolations:
                raise ValueError(f"{self.name}: -pc_type mg needs a grid that can be coarsened "
                                 "(even cell counts); use gamg or hypre")
            pc = self.ksp.getPC()
            pc.setType("mg")
            n_levels = len(interpolations) + 1
            pc.setMGLevels(n_levels)
            for k, P in enumerate(interpolations):      # level n_levels-1 is the finest
                pc.setMGInterpolation(n_levels - 1 - k, P)
            galerkin = coarse_operators is None or self.options.get("pc_mg_galerkin", "none") != "none"
            if not galerkin:
                for k, A in enumerate(coarse_operators):
                    level = n_levels - 2 - k
                    ksp_l = pc.getMGCoarseSolve() if level == 0 else pc.getMGSmoother(level)
                    ksp_l.setOperators(A)
            defaults = {"pc_mg_galerkin": "both" if galerkin else "none", "mg_levels_ksp_type": "chebyshev",
                        "mg_levels_pc_type": "jacobi", "mg_coarse_pc_type": "redundant",
                        "mg_coarse_redundant_pc_type": "svd" if self.nullspace is not None else "lu"}
            for key, val in defaults.items():
                self.options.setdefault(key, val)
        with self._options_in_database():
            self.ksp.setFromOptions()
            self.ksp.setUp()

    @contextmanager
    def _options_in_database(self):
        """PETSc's options database holds at most 512 entries: insert this solver's options only while the
        KSP and its preconditioner (incl. multigrid levels) read them, then remove them again. Options
        already in the database under this prefix (PETSC_OPTIONS) win and stay."""
        opts = self.PETSc.Options()
        inserted = [key for key in self.options if not opts.hasName(self.prefix + key)]
        for key in inserted:
            opts.setValue(self.prefix + key, self.options[key])
        try:
            yield
        finally:
            for key in inserted:
                opts.delValue(self.prefix + key)

    def solve(self, rhs, x, warm_start=False, reuse=False) -> int:
        """Solve A x = rhs. warm_start: False (zero guess), True (x as given) or "if_better": keep x only
        if its residual is below |rhs| (one extra mat-vec), so a stale guess never costs iterations.
        reuse: when the operator, rhs and (with a warm start) the guess x are those of this solver's last
        reusable solve on every rank, x becomes that solve's solution without solving (collective): the
        coupling iterations of a step repeat the viscous predictor of the same saved state."""
        if reuse:
            key = self._solve_key(rhs, x, warm_start)
            if self._reuse_matches(key):
                x.setArray(self._reusable[1])
                self.iterations, self.residual, self.warm_started = self._reusable[2]
                self.reused += 1
                return self.iterations
        if self.nullspace is not None:
            self.nullspace.remove(rhs)
        if warm_start == "if_better":
            if self._work is None:
                self._work = rhs.duplicate()
            self.matrix.mult(x, self._work)
            self._work.aypx(-1.0, rhs)                       # rhs - A x
            warm_start = self._work.norm() < rhs.norm()
            if not warm_start:
                x.set(0.0)
        self.warm_started = bool(warm_start)
        self.ksp.setInitialGuessNonzero(bool(warm_start))
        t0 = time.perf_counter()
        if self._reads_options_at_solve:
            with self._options_in_database():      # -ksp_converged_reason, -ksp_view are read here
                self.ksp.solve(rhs, x)
        else:
            self.ksp.solve(rhs, x)
        self.time_s += time.perf_counter() - t0
        reason = self.ksp.getConvergedReason()
        self.iterations = self.ksp.getIterationNumber()
        self.residual = self.ksp.getResidualNorm()
        self.total_iterations += self.iterations
        self.solves += 1
        if reason < 0:
            raise RuntimeError(f"fluid {self.name} solve diverged (PETSc reason {reason}, "
                               f"{self.iterations} iterations, residual {self.residual:.3e}); "
                               f"check linear_solvers.{self.name} and the time step")
        log.debug("%s: %d iterations, residual %.3e", self.name, self.iterations, self.residual)
        if reuse:
            self._reusable = (key, x.getArray(readonly=True).copy(),
                              (self.iterations, self.residual, self.warm_started))
        return self.iterations

    def _solve_key(self, rhs, x, warm_start):
        """What a solve's result depends on: the operator (object and PETSc state), the warm-start mode,
        copies of rhs and of the guess (when it is used)."""
        guess = x.getArray(readonly=True).copy() if warm_start else None
        return (self.matrix, self.matrix.stateGet(), warm_start, rhs.getArray(readonly=True).copy(), guess)

    def _reuse_matches(self, key) -> bool:
        last = None if self._reusable is None else self._reusable[0]
        same = (last is not None and last[0] is key[0] and last[1:3] == key[1:3]
                and _same_array(last[3], key[3]) and _same_array(last[4], key[4]))
        comm = self.ksp.getComm().tompi4py()
        if comm.Get_size() > 1:
            from mpi4py import MPI
            same = bool(comm.allreduce(same, op=MPI.LAND))
        return same

    def destroy(self) -> None:
        self.ksp.destroy()
        if self.nullspace is not None:
            self.nullspace.destroy()

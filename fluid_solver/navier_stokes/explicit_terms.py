"""The explicit terms of a step, computed once per distinct velocity field.

Every coupling iteration restarts the step from the same saved u^n (participant.py), so the advection
N(u^n) and the stability limits are the same in each of them; on the seed spool they were a quarter of an
iteration (benchmarks/spool_fluid_iteration.py). `ExplicitTermsCache`, a mixin of both discretisations,
keeps the last explicit state with the terms computed from it and hands them out again while the velocity
is unchanged: the owned face values are compared bit for bit on every rank (a few ms) and the decision is
all-reduced, so that every rank takes the same collective path (ghost exchange, mat-vecs, the CFL
reduction). The results are those of a fresh computation, exactly; the cached terms are read-only arrays.

A discretisation implements `_explicit_state(u)`, `_advection(state, scheme)` and
`_stability_limits(u, state, nu)` (what discretisation.py lists without the underscore) and calls
`forget_explicit_terms()` when its grid changes.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class _Memo(NamedTuple):
    vecs: tuple          # the face Vecs the state was taken from
    values: list         # copies of their owned values then
    state: object
    terms: dict          # (name, parameter) -> the term computed from `state`


def _read_only(value):
    if isinstance(value, list):
        for a in value:
            if isinstance(a, np.ndarray):
                a.flags.writeable = False
    return value


class ExplicitTermsCache:
    _explicit_memo: _Memo | None = None

    def explicit_state(self, u):
        """What the explicit terms read for the face Vecs u: the last state again if u holds the same
        values (collective)."""
        values = [u[d].getArray(readonly=True) for d in range(3)]
        memo = self._explicit_memo
        same = (memo is not None and all(a is b for a, b in zip(memo.vecs, u))
                and all(m.shape == v.shape and np.array_equal(m, v) for m, v in zip(memo.values, values)))
        if self.size > 1:
            from mpi4py import MPI
            same = bool(self.mpi.allreduce(same, op=MPI.LAND))
        if same:
            return memo.state
        state = self._explicit_state(u)
        self._explicit_memo = _Memo(tuple(u), [v.copy() for v in values], state, {})
        return state

    def advection(self, state, scheme: str) -> list:
        """N(u) [m/s^2] of an explicit state, per component (owned faces)."""
        return self._memoised(state, ("advection", scheme), lambda: self._advection(state, scheme))

    def stability_limits(self, u, state, nu: float) -> dict:
        """{dt_cfl, dt_diffusion} [s] of an explicit state."""
        return self._memoised(state, ("limits", nu), lambda: self._stability_limits(u, state, nu))

    def forget_explicit_terms(self) -> None:
        self._explicit_memo = None

    def _memoised(self, state, key, compute):
        memo = self._explicit_memo
        if memo is None or memo.state is not state:
            return compute()
        if key not in memo.terms:
            memo.terms[key] = _read_only(compute())
        return memo.terms[key]

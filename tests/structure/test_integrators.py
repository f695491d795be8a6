"""Time integration: energy conservation, Rayleigh damping from the decay, agreement of the three schemes."""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from beams import TUBE, cantilever
from structure_solver.timoshenko.eigen import natural_modes
from structure_solver.timoshenko.integrators import GeneralizedAlpha, Newmark

L = 15 * TUBE.outer_diameter
SPOOL = Path(__file__).resolve().parents[2] / "cases" / "spool_pluck.yaml"


def _energy(beam, s):
    return 0.5 * s.v @ (beam.M @ s.v) + 0.5 * s.u @ (beam.K @ s.u)


def _tip_release(beam):
    """Initial condition: the deflected shape under a tip force (excites many modes), at rest."""
    f = np.zeros(beam.ndof)
    f[-5] = 1.0e4
    return __import__("scipy.sparse.linalg", fromlist=["spsolve"]).spsolve(beam.K.tocsc(), f)


def test_newmark_conserves_energy_to_round_off():
    """Average acceleration is the trapezoidal rule: for M a + K u = 0 it conserves 1/2 v'Mv + 1/2 u'Ku
    exactly; what remains is round-off of the sparse solves (measured ~1e-14 relative over 2000 steps)."""
    beam = cantilever(L, 10)
    integ = Newmark(beam.M, beam.C, beam.K)
    u0 = _tip_release(beam)
    s = integ.initial_state(u0, np.zeros_like(u0), np.zeros_like(u0))
    e0 = _energy(beam, s)
    dt = 1.0 / (15.2 * 40)     # 40 steps per fundamental period
    drift = []
    for _ in range(2000):
        s = integ.step(s, dt, np.zeros_like(u0))
        drift.append(_energy(beam, s) / e0 - 1)
    assert np.max(np.abs(drift)) < 1e-11


def test_generalized_alpha_conserves_energy_with_rho_one():
    """rho_inf = 1 is the midpoint form of average acceleration: energy conserved to round-off as well."""
    beam = cantilever(L, 10)
    u0 = _tip_release(beam)
    integ = GeneralizedAlpha(beam.M, beam.C, beam.K, spectral_radius=1.0)
    s = integ.initial_state(u0, np.zeros_like(u0), np.zeros_like(u0))
    e0 = _energy(beam, s)
    for _ in range(400):
        s = integ.step(s, 1.0 / (15.2 * 40), np.zeros_like(u0))
    assert abs(_energy(beam, s) / e0 - 1) < 1e-11


def _amplification_matrix(integ_factory, omega_dt):
    """The one-step map of (u, v, a) for the single-DOF system u'' + omega^2 u = 0 (omega = 1, dt = omega_dt),
    built column by column from the integrator's own `step`."""
    import scipy.sparse as sp

    from structure_solver.timoshenko.integrators import State

    integ = integ_factory(sp.csr_matrix([[1.0]]), sp.csr_matrix([[0.0]]), sp.csr_matrix([[1.0]]))
    cols = []
    for e in np.eye(3):
        s = State(0.0, e[:1].copy(), e[1:2].copy(), e[2:].copy(), np.zeros(1))
        n = integ.step(s, omega_dt, np.zeros(1))
        cols.append([n.u[0], n.v[0], n.a[0]])
    return np.array(cols).T


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
def test_generalized_alpha_spectral_radius(rho):
    """Chung-Hulbert: the amplification matrix's spectral radius tends to rho_inf as omega dt -> infinity
    (checked at omega dt = 1e6 to 2e-4: measured < 1e-6, except 1.0e-4 at rho_inf = 0 where the limit root is
    triple and is approached as (omega dt)^(-2/3)), and stays ~1 for resolved modes
    (omega dt = 0.1: 1 - O((omega dt)^3) dissipation, < 1e-3)."""
    factory = lambda M, C, K: GeneralizedAlpha(M, C, K, spectral_radius=rho)  # noqa: E731
    high = np.max(np.abs(np.linalg.eigvals(_amplification_matrix(factory, 1.0e6))))
    low = np.max(np.abs(np.linalg.eigvals(_amplification_matrix(factory, 0.1))))
    assert abs(high - rho) < 2e-4
    assert 1 - 1e-3 < low <= 1 + 1e-12
    newmark = np.max(np.abs(np.linalg.eigvals(_amplification_matrix(Newmark, 1.0e6))))
    assert abs(newmark - 1) < 1e-4          # average acceleration never dissipates


def _decay_damping_ratio(signal, dt):
    """zeta from the envelope of a free decay: peaks (parabolic refinement), ln(peak) slope = -zeta omega_n,
    peak spacing = damped period."""
    i = np.nonzero((signal[1:-1] > signal[:-2]) & (signal[1:-1] >= signal[2:]))[0] + 1
    y0, y1, y2 = signal[i - 1], signal[i], signal[i + 1]
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    t_peak = (i + shift) * dt
    peak = y1 - 0.25 * (y0 - y2) * shift
    sigma = -np.polyfit(t_peak, np.log(peak), 1)[0]
    omega_d = 2 * math.pi / np.mean(np.diff(t_peak))
    return sigma / math.hypot(omega_d, sigma)


@pytest.mark.parametrize("mode", [0, 2], ids=["mode 1", "mode 2"])
def test_rayleigh_damping_ratio_from_decay(mode):
    """Release the beam in one mode shape; the modal amplitude decays with zeta = gamma/(2 w) + beta w/2.
    Newmark at 200 steps per period changes the decay rate by O((w dt)^2) ~ 1e-3; checked to 1 %."""
    gamma, beta = 0.5, 1.0e-4
    beam = cantilever(L, 16, rayleigh=(gamma, beta))
    modes = natural_modes(beam.K, beam.M, 4)        # modes 0/1 and 2/3 are the two planes of bends 1, 2
    phi, omega = modes.shapes[:, mode], modes.omega[mode]
    zeta = gamma / (2 * omega) + beta * omega / 2
    integ = Newmark(beam.M, beam.C, beam.K)
    s = integ.initial_state(phi, np.zeros_like(phi), np.zeros_like(phi))
    dt = 2 * math.pi / omega / 200
    eta = [phi @ (beam.M @ s.u)]
    for _ in range(200 * 12):
        s = integ.step(s, dt, np.zeros_like(phi))
        eta.append(phi @ (beam.M @ s.u))
    measured = _decay_damping_ratio(np.array(eta), dt)
    assert 0.005 < zeta < 0.05                   # a damping level the check can resolve
    assert abs(measured / zeta - 1) < 0.01, (measured, zeta)


def _pluck(integrator_name, dt, end, options=None, load=None):
    """The spool's pluck in vacuum (no fluid loads): probe displacement history about the static state."""
    from coupler.solver_api import SolverContext
    from structure_solver.timoshenko.participant import build

    case = yaml.safe_load(SPOOL.read_text())
    st = case["structure"]
    st["integrator"] = integrator_name
    st["modes"] = 0
    st["loads"][0].update(load or {})
    if options:
        st[integrator_name] = options
    solver = build(SolverContext(case, SPOOL.parent, None))
    zero = np.zeros((solver.beam.n_nodes, 6))
    static = solver.beam.static_displacement.reshape(-1, 6)[solver.beam.probes["probe"], :3]
    rows = []
    for n in range(int(round(end / dt))):
        solver.begin_step(n * dt, dt)
        solver.solve(zero)
        rows.append(solver.commit()["probes/probe/displacement"] - static)
    return np.array(rows)


MODAL = {"modes": 30, "relative_tolerance": 1e-8, "absolute_tolerance": 1e-12}


def test_three_integrators_agree_on_the_spool_pluck():
    """The case's pluck (1 kN x 3 for 10 ms) on the spool, dt = 0.5 ms, 1 s: newmark and generalized_alpha
    (rho_inf 0.9) against modal_rkf45 (30 modes, RKF tolerance 1e-8: its truncation error, 30 vs 60 modes, is
    ~5e-4 of the peak). The 10 ms pulse excites modes up to ~100 Hz (omega dt ~ 0.3 at 0.5 ms), so the implicit
    schemes' phase error is still visible: measured max difference 1.5 % (newmark) and 1.6 % (gen.-alpha) of the
    peak dynamic displacement (3.6 % at dt = 1 ms); checked to 2.5 %."""
    dt, end = 5.0e-4, 1.0
    modal = _pluck("modal_rkf45", dt, end, MODAL)
    scale = np.max(np.abs(modal))
    assert scale > 1e-5     # the pluck moved the probe (peak ~0.5 mm)
    for name, options in (("newmark", None), ("generalized_alpha", {"spectral_radius": 0.9})):
        diff = np.max(np.abs(_pluck(name, dt, end, options) - modal)) / scale
        assert diff < 0.025, (name, diff)


def test_implicit_schemes_converge_to_modal_at_second_order():
    """A smooth load (1 kN x 3, 2 Hz harmonic) so that the asymptotic order shows: the difference to the
    modal solution drops by 4 per halving of dt (measured 3.9-4.1; 0.047 % at 2 ms)."""
    harmonic = {"type": "harmonic", "frequency": 2.0}
    diffs = {"newmark": [], "generalized_alpha": []}
    for dt in (4.0e-3, 2.0e-3, 1.0e-3):
        modal = _pluck("modal_rkf45", dt, 1.0, MODAL, harmonic)
        for name in diffs:
            diffs[name].append(np.max(np.abs(_pluck(name, dt, 1.0, None, harmonic) - modal)) / np.max(np.abs(modal)))
    for name, d in diffs.items():
        order = np.log2(np.array(d[:-1]) / np.array(d[1:]))
        assert np.all((order > 1.8) & (order < 2.3)), (name, order, d)
        assert d[1] < 1e-3

"""Small flow configurations shared by the fluid tests (quasi-2D: one cell in z, periodic z)."""
import numpy as np

FACES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
PERIODIC = {f: "periodic" for f in FACES}

#: Ghia, Ghia & Shin (1982), as quoted in docs/references.md §6: (probe name, point (x, y), component, value)
GHIA = {
    100: {"u_0.9766": 0.84123, "u_0.5": -0.20581, "u_0.1719": -0.10150, "v_0.2344": 0.17527, "v_0.8047": -0.24533},
    400: {"u_0.9766": 0.75837, "u_0.5": -0.11477, "u_0.1719": -0.24299, "v_0.2344": 0.30174, "v_0.8047": -0.38598},
}


def taylor_green_config(n, nu=0.05, **extra):
    """Periodic box [0, 2 pi]^2 x one cell, U = 1, k = 1, rho = 1."""
    L = 2.0 * np.pi
    cfg = dict(domain={"lower": [0.0, 0.0, 0.0], "upper": [L, L, L / n]}, base_cells=[n, n, 1],
               boundaries=dict(PERIODIC), density=1.0, viscosity=nu,
               initial_condition={"type": "taylor_green", "amplitude": 1.0})
    cfg.update(extra)
    return cfg


def cavity_config(n, Re, **extra):
    """Unit lid-driven cavity, lid y_max moving at 1 m/s, rho = 1, mu = 1/Re; Ghia probes on the centre lines."""
    probes = [{"name": f"u_{y}", "point": [0.5, y, 0.5 / n]} for y in (0.9766, 0.5, 0.1719)]
    probes += [{"name": f"v_{x}", "point": [x, 0.5, 0.5 / n]} for x in (0.2344, 0.8047)]
    cfg = dict(domain={"lower": [0.0, 0.0, 0.0], "upper": [1.0, 1.0, 1.0 / n]}, base_cells=[n, n, 1],
               boundaries={"x_min": "wall", "x_max": "wall", "y_min": "wall",
                           "y_max": {"type": "wall", "velocity": [1.0, 0.0, 0.0]},
                           "z_min": "periodic", "z_max": "periodic"},
               density=1.0, viscosity=1.0 / Re, probes=probes)
    cfg.update(extra)
    return cfg


def velocity_error(solver):
    """Max-norm error [m/s] of u, v against the exact Taylor-Green solution at solver.t."""
    exact, _ = solver.taylor_green(solver.t, *solver.tg)
    return max(float(np.abs(solver.u[d].getArray() - exact[d]).max()) for d in range(3))


def observed_orders(errors, ratio=2.0):
    e = np.asarray(errors, dtype=float)
    return np.log(e[:-1] / e[1:]) / np.log(ratio)

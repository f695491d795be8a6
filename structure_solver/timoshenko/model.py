"""`Beam`: a pipe structure as global sparse matrices (scipy.sparse CSR) and a static load vector.

K = elastic + geometric (axial force) + support springs [N/m, N m/rad]; M = consistent element mass +
point masses [kg, kg m2]; C = gamma M + beta K (Rayleigh) [N s/m]; W = submerged self-weight + point-mass
weights + floater forces [N]. The static state is q = K^-1 W.

Global DOF of node i: 6 i + (ux, uy, uz, rx, ry, rz), global axes.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from structure_solver.timoshenko import element as el
from structure_solver.timoshenko.errors import StructureInputError
from structure_solver.timoshenko.geometry import CentreLine
from structure_solver.timoshenko.section import PipeSection


@dataclass
class NamedPoint:
    """A load, probe, support, mass or floater resolved to a node."""

    node: int
    spec: dict = field(default_factory=dict)


def _vec3(value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    return np.full(3, float(arr)) if arr.ndim == 0 else arr.reshape(3)


def resolve_structure(case: dict) -> dict:
    """The `structure:` section with schema defaults filled in (a case straight from YAML works as well as
    one that went through the coupler's loader; filling is idempotent)."""
    from coupler.case import fill_defaults

    from structure_solver.timoshenko.schema import SCHEMA

    return fill_defaults(SCHEMA, copy.deepcopy(case["structure"]))


def axial_force_from_case(value, section: PipeSection) -> float:
    """Constant effective axial force [N], tension positive (schema `axial_force`)."""
    if isinstance(value, dict):
        p_i = float(value.get("internal_pressure", 0.0))
        p_e = float(value.get("external_pressure", 0.0))
        return p_i * section.bore_area - p_e * np.pi / 4 * section.outer_diameter ** 2
    return float(value)


class Beam:
    """Beam model on given nodes (n, 3) [m] and elements (e, 2) with one pipe section."""

    def __init__(self, nodes, elements, section: PipeSection, *, axial_force: float = 0.0,
                 fluid_density: float = 0.0, gravity=(0.0, 0.0, 0.0), rayleigh=(0.0, 0.0)):
        self.nodes = np.asarray(nodes, dtype=float).reshape(-1, 3)
        self.elements = np.asarray(elements, dtype=np.int64).reshape(-1, 2)
        self.section = section
        self.axial_force = float(axial_force)
        self.fluid_density = float(fluid_density)
        self.gravity = _vec3(gravity)
        self.rayleigh = (float(rayleigh[0]), float(rayleigh[1]))
        self.n_nodes = self.nodes.shape[0]
        self.ndof = 6 * self.n_nodes
        self.lengths, self.rotations = el.local_axes(self.nodes[self.elements[:, 0]],
                                                     self.nodes[self.elements[:, 1]])
        self._springs = np.zeros(self.ndof)          # diagonal support springs
        self._lumped_mass = np.zeros(self.ndof)      # point masses (translational DOFs)
        self._point_forces = np.zeros(self.ndof)     # floaters [N]
        self.probes: dict[str, int] = {}
        self.loads: list[NamedPoint] = []
        self._assembled = False

    # -- model building -----------------------------------------------------------------------------------
    def add_support(self, node: int, stiffness, rotational_stiffness) -> None:
        self._springs[6 * node:6 * node + 3] += _vec3(stiffness)
        self._springs[6 * node + 3:6 * node + 6] += _vec3(rotational_stiffness)
        self._assembled = False

    def add_point_mass(self, node: int, mass: float) -> None:
        self._lumped_mass[6 * node:6 * node + 3] += float(mass)
        self._assembled = False

    def add_point_force(self, node: int, force) -> None:
        self._point_forces[6 * node:6 * node + 3] += _vec3(force)
        self._assembled = False

    # -- element data ---------------------------------------------------------------------------------------
    @property
    def shear_parameter(self) -> np.ndarray:
        """Phi = 12 E I / (kappa G A L^2) per element [-]."""
        s = self.section
        return 12 * s.youngs_modulus * s.second_moment / (s.kappa * s.shear_modulus * s.area * self.lengths ** 2)

    @property
    def tributary_lengths(self) -> np.ndarray:
        """Length of pipe carried by each node [m] (half of each adjacent element)."""
        half = np.repeat(self.lengths / 2, 2)
        return np.bincount(self.elements.ravel(), weights=half, minlength=self.n_nodes)

    def dofs(self, node: int) -> np.ndarray:
        return 6 * node + np.arange(6)

    def _element_dofs(self) -> np.ndarray:
        return (6 * self.elements[:, :, None] + np.arange(6)).reshape(-1, 12)

    def _scatter(self, stacks: np.ndarray) -> sp.csr_matrix:
        idx = self._element_dofs()
        rows = np.broadcast_to(idx[:, :, None], stacks.shape).ravel()
        cols = np.broadcast_to(idx[:, None, :], stacks.shape).ravel()
        return sp.coo_matrix((stacks.ravel(), (rows, cols)), shape=(self.ndof, self.ndof)).tocsr()

    # -- assembly -------------------------------------------------------------------------------------------
    def assemble(self) -> "Beam":
        """Build K, M, C, W and the static state (vectorised over all elements)."""
        s, L, phi = self.section, self.lengths, self.shear_parameter
        ones = np.ones_like(L)
        T = el.transformation(self.rotations)
        k_loc = el.local_stiffness(L, s.youngs_modulus * s.area * ones, s.shear_modulus * s.polar_moment * ones,
                                   s.youngs_modulus * s.second_moment * ones, phi)
        if self.axial_force != 0.0:
            k_loc = k_loc + el.local_geometric(L, self.axial_force * ones, phi)
        rho_i = s.rotary_inertia_per_length
        m_loc = el.local_mass(L, s.mass_per_length * ones, rho_i * ones, 2 * rho_i * ones, phi)
        self.K = (self._scatter(el.to_global(T, k_loc)) + sp.diags(self._springs)).tocsr()
        self.M = (self._scatter(el.to_global(T, m_loc)) + sp.diags(self._lumped_mass)).tocsr()
        gamma, beta = self.rayleigh
        self.C = (gamma * self.M + beta * self.K).tocsr()
        self.W = self._static_loads(T)
        self._assembled = True
        self._static = None
        return self

    def _static_loads(self, T: np.ndarray) -> np.ndarray:
        """Consistent nodal loads of the uniform submerged weight + point-mass weights + floaters [N, N m]."""
        s, L = self.section, self.lengths
        q = s.submerged_mass_per_length(self.fluid_density) * self.gravity      # (3,) N/m, global
        q_loc = self.rotations @ q                                              # (e, 3) local components
        f_loc = np.zeros((L.size, 12))
        f_loc[:, [0, 6]] = (q_loc[:, 0] * L / 2)[:, None]
        f_loc[:, [1, 7]] = (q_loc[:, 1] * L / 2)[:, None]
        f_loc[:, [2, 8]] = (q_loc[:, 2] * L / 2)[:, None]
        # fixed-end moments q L^2 / 12 (the same for the Timoshenko element); t_y = -dw/dx flips the x-z plane
        f_loc[:, 5], f_loc[:, 11] = q_loc[:, 1] * L ** 2 / 12, -q_loc[:, 1] * L ** 2 / 12
        f_loc[:, 4], f_loc[:, 10] = -q_loc[:, 2] * L ** 2 / 12, q_loc[:, 2] * L ** 2 / 12
        f_glob = np.einsum("eji,ej->ei", T, f_loc)
        W = np.bincount(self._element_dofs().ravel(), weights=f_glob.ravel(), minlength=self.ndof)
        W += self._lumped_mass * np.tile(np.r_[self.gravity, 0.0, 0.0, 0.0], self.n_nodes)
        return W + self._point_forces

    def require_assembled(self) -> "Beam":
        return self if self._assembled else self.assemble()

    @property
    def static_displacement(self) -> np.ndarray:
        """q = K^-1 W [m, rad]."""
        self.require_assembled()
        if self._static is None:
            try:
                self._static = spla.splu(self.K.tocsc()).solve(self.W)
            except RuntimeError as exc:  # singular K: the structure is not held
                raise StructureInputError(f"the stiffness matrix is singular ({exc}); the structure needs "
                                          f"supports that hold every rigid-body motion", ("supports",)) from None
        return self._static

    def support_reactions(self, u: np.ndarray) -> np.ndarray:
        """(ndof,) forces and moments of the support springs on the structure at displacement u [N, N m]."""
        return -self._springs * u

    def node_mass_per_length(self) -> np.ndarray:
        """Structural mass per length at every node incl. coating and contents [kg/m] (uniform section)."""
        return np.full(self.n_nodes, self.section.mass_per_length)

    def energy(self, u: np.ndarray, v: np.ndarray) -> float:
        """Kinetic + strain energy about the static state [J]: 1/2 v'Mv + 1/2 (u-q)'K(u-q)."""
        du = u - self.static_displacement
        return 0.5 * float(v @ (self.M @ v)) + 0.5 * float(du @ (self.K @ du))

    # -- from a case file ----------------------------------------------------------------------------------
    @classmethod
    def from_case(cls, case: dict, assemble: bool = True) -> "Beam":
        """The structure of a case dict (whole case; reads `structure` and `fluid.density`)."""
        st = resolve_structure(case)
        fluid = case.get("fluid") or {}
        fluid_density = float(fluid.get("density", 0.0) or 0.0)
        section = PipeSection.from_case(st)
        if section.inner_diameter >= section.outer_diameter:
            raise StructureInputError("section.inner_diameter must be smaller than outer_diameter",
                                      ("section", "inner_diameter"))
        geo = st["geometry"]
        line = CentreLine(geo["points"], geo["bend_radius"])
        tol = float(geo["point_tolerance"])
        named = []  # (list key, index, spec)
        for key in ("supports", "point_masses", "buoyancy", "loads", "probes"):
            for i, spec in enumerate(st[key]):
                named.append((key, i, spec))
        stations = [line.locate(spec["point"], tol, (key, i, "point"), f"{key}[{i}].point")
                    for key, i, spec in named]
        nodes, elements, station_nodes = line.mesh(float(geo["element_length"]), stations,
                                                   float(geo["bend_max_angle"]))
        damping = st["damping"]
        beam = cls(nodes, elements, section, axial_force=axial_force_from_case(st["axial_force"], section),
                   fluid_density=fluid_density, gravity=st["gravity"],
                   rayleigh=(damping["mass"], damping["stiffness"]))
        beam.centre_line = line
        beam.config = st
        names = set()
        for (key, i, spec), node in zip(named, station_nodes):
            node = int(node)
            if key == "supports":
                beam.add_support(node, spec["stiffness"], spec["rotational_stiffness"])
            elif key == "point_masses":
                beam.add_point_mass(node, spec["mass"])
            elif key == "buoyancy":
                beam.add_point_force(node, spec["force"])
            else:
                if (key, spec["name"]) in names:
                    raise StructureInputError(f"{key}[{i}].name {spec['name']!r} is used twice", (key, i, "name"))
                names.add((key, spec["name"]))
                if key == "loads":
                    beam.loads.append(NamedPoint(node, spec))
                else:
                    beam.probes[spec["name"]] = node
        if not st["supports"]:
            raise StructureInputError("the structure has no supports (it would float away)", ("supports",))
        return beam.assemble() if assemble else beam

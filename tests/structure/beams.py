"""Straight steel tubes for the verification tests (built through the library API, no case file)."""
from __future__ import annotations

import numpy as np

from structure_solver.timoshenko.model import Beam
from structure_solver.timoshenko.section import PipeSection

#: the seed case's 10" schedule-120 steel tube, bare (no coating, empty), so that rho I is the steel's
TUBE = PipeSection(youngs_modulus=2.07e11, poisson_ratio=0.29, steel_density=7850.0,
                   outer_diameter=0.27305, inner_diameter=0.23017)
#: support springs far stiffer than the beam (12 EI / h^3 is ~1e11 N/m at the finest mesh used), so that the
#: penalty changes frequencies by < 1e-7 relative
RIGID = 1.0e16


def straight_tube(length, elements, direction=(1.0, 0.0, 0.0), section=TUBE, axial_force=0.0, **kwargs):
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    nodes = np.outer(np.linspace(0.0, length, elements + 1), d)
    conn = np.stack([np.arange(elements), np.arange(1, elements + 1)], axis=1)
    return Beam(nodes, conn, section, axial_force=axial_force, **kwargs)


def cantilever(length, elements, **kwargs):
    beam = straight_tube(length, elements, **kwargs)
    beam.add_support(0, RIGID, RIGID)
    return beam.assemble()


def simply_supported(length, elements, **kwargs):
    """Pinned at both ends (all translations), torsion held at the root; beam along global x."""
    beam = straight_tube(length, elements, **kwargs)
    beam.add_support(0, RIGID, [RIGID, 0.0, 0.0])
    beam.add_support(elements, RIGID, 0.0)
    return beam.assemble()


def section_constants(section=TUBE):
    """EI [N m2], kappa G A [N], rho A [kg/m], rho I [kg m]."""
    s = section
    return (s.youngs_modulus * s.second_moment, s.kappa * s.shear_modulus * s.area, s.mass_per_length,
            s.rotary_inertia_per_length)


def bending_pairs(beam, count):
    """The lowest `count` bending frequencies [Hz] of a beam along x, each as the (y, z) pair (2 values)."""
    from structure_solver.timoshenko.eigen import natural_modes, translational_shares

    modes = natural_modes(beam.K, beam.M, 2 * count + 6)
    shares = translational_shares(modes, beam.M)
    bending = (shares[:, 1] + shares[:, 2]) > 0.5
    f = modes.frequencies_hz[bending][:2 * count]
    return f.reshape(count, 2)

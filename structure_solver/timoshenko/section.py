"""Pipe cross-section: a steel tube that carries all stiffness; coating and contents add mass and weight only.

All values per unit length of pipe, SI: areas [m2], second moments [m4], mass [kg/m], weight [N/m].
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def cowper_hollow_circle(poisson_ratio: float, diameter_ratio: float) -> float:
    """Cowper's shear coefficient of a hollow circle, m = D_i / D_o (docs/references.md §2 "Timoshenko beam")."""
    nu, m2 = poisson_ratio, diameter_ratio ** 2
    return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


@dataclass(frozen=True)
class PipeSection:
    youngs_modulus: float          # E [Pa]
    poisson_ratio: float           # nu [-]
    steel_density: float           # [kg/m3]
    outer_diameter: float          # steel D_o [m]
    inner_diameter: float = 0.0    # steel D_i [m]
    shear_coefficient: object = "cowper"
    coating_thickness: float = 0.0     # [m]
    coating_density: float = 0.0       # [kg/m3]
    contents_density: float = 0.0      # [kg/m3]

    # -- stiffness (steel only) -----------------------------------------------------------------------------
    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2 * (1 + self.poisson_ratio))

    @property
    def area(self) -> float:
        return math.pi / 4 * (self.outer_diameter ** 2 - self.inner_diameter ** 2)

    @property
    def second_moment(self) -> float:
        """I about any diameter [m4] (I_y = I_z for a tube)."""
        return math.pi / 64 * (self.outer_diameter ** 4 - self.inner_diameter ** 4)

    @property
    def polar_moment(self) -> float:
        """Torsion constant J = 2 I of a circular tube [m4]."""
        return 2 * self.second_moment

    @property
    def kappa(self) -> float:
        if self.shear_coefficient == "cowper":
            return cowper_hollow_circle(self.poisson_ratio, self.inner_diameter / self.outer_diameter)
        return float(self.shear_coefficient)

    # -- mass and hydrodynamic size -----------------------------------------------------------------------
    @property
    def coated_diameter(self) -> float:
        """Outer diameter including the coating [m]: what the fluid sees."""
        return self.outer_diameter + 2 * self.coating_thickness

    @property
    def coating_area(self) -> float:
        return math.pi / 4 * (self.coated_diameter ** 2 - self.outer_diameter ** 2)

    @property
    def bore_area(self) -> float:
        return math.pi / 4 * self.inner_diameter ** 2

    @property
    def mass_per_length(self) -> float:
        """Steel + coating + contents [kg/m]."""
        return (self.steel_density * self.area + self.coating_density * self.coating_area
                + self.contents_density * self.bore_area)

    @property
    def rotary_inertia_per_length(self) -> float:
        """rho I of the parts that rotate with the section, steel and coating [kg m]. The contents are a fluid
        that does not spin with the section's bending rotation, so they add translation inertia only."""
        coating_i = math.pi / 64 * (self.coated_diameter ** 4 - self.outer_diameter ** 4)
        return self.steel_density * self.second_moment + self.coating_density * coating_i

    def displaced_mass_per_length(self, fluid_density: float) -> float:
        """Mass of the external fluid displaced by the coated pipe [kg/m]."""
        return fluid_density * math.pi / 4 * self.coated_diameter ** 2

    def submerged_mass_per_length(self, fluid_density: float) -> float:
        """Mass whose weight the pipe carries in the fluid [kg/m] (negative = it floats)."""
        return self.mass_per_length - self.displaced_mass_per_length(fluid_density)

    @classmethod
    def from_case(cls, structure: dict) -> "PipeSection":
        """From a `structure` section with the schema's defaults filled in (model.resolve_structure)."""
        mat, sec = structure["material"], structure["section"]
        coating = sec["coating"]
        return cls(youngs_modulus=float(mat["youngs_modulus"]), poisson_ratio=float(mat["poisson_ratio"]),
                   steel_density=float(mat["density"]), outer_diameter=float(sec["outer_diameter"]),
                   inner_diameter=float(sec["inner_diameter"]), shear_coefficient=sec["shear_coefficient"],
                   coating_thickness=float(coating["thickness"]), coating_density=float(coating["density"]),
                   contents_density=float(sec["contents_density"]))

"""The case's `refinement` section and the regrid driver: tags -> hierarchy -> numbering.

    refinement: {levels: 2, buffer_cells: 4, efficiency: 0.7, regrid_interval: 10,
                 vorticity_threshold: null, vorticity_fraction: null, max_box_size: null, min_box_size: 2}

`REFINEMENT_PROPERTIES` is the JSON-schema fragment for navier_stokes/schema.py (plain data, no heavy
imports), with the defaults the loader fills in. `regrid` builds a hierarchy around the Lagrangian
points (and optionally where |omega| exceeds a threshold on a level) for the fluid's rank count.
"""
from __future__ import annotations

from dataclasses import dataclass

REFINEMENT_PROPERTIES = {
    "levels": {"type": "integer", "minimum": 0, "maximum": 6, "default": 0,
               "description": "refinement levels above the base grid (ratio 2 each, no time subcycling); 0 = uniform"},
    "buffer_cells": {"type": "integer", "minimum": 0, "default": 4,
                     "description": "finest-level cells added around the kernel support of every surface point "
                                    "(room to move between regrids), cells"},
    "efficiency": {"type": "number", "exclusiveMinimum": 0, "maximum": 1, "default": 0.7,
                   "description": "Berger-Rigoutsos: minimum fraction of tagged cells in a box, 1"},
    "regrid_interval": {"type": "integer", "minimum": 1, "default": 10,
                        "description": "time steps between regrids (the body moves less than buffer_cells "
                                       "finest cells in that time), steps"},
    "regrid_fraction": {"type": "number", "exclusiveMinimum": 0, "maximum": 1, "default": 0.5,
                        "description": "also regrid at a step where a surface point has moved this fraction of "
                                       "buffer_cells finest cells since the last regrid, 1"},
    "vorticity_threshold": {"type": ["number", "null"], "minimum": 0, "default": None,
                            "description": "also refine where |vorticity| exceeds this, 1/s (null: surface only)"},
    "vorticity_fraction": {"type": ["number", "null"], "minimum": 0, "maximum": 1, "default": None,
                           "description": "also refine where |vorticity| exceeds this fraction of its largest value "
                                          "on the grid: the viscous layer (0.05 reaches ~3 Stokes-layer "
                                          "thicknesses, exp(-3)) and the vortical region around a body; default "
                                          "(null) 0.05 around a no-slip immersed body, off otherwise; 0: off, 1"},
    "max_box_size": {"type": ["integer", "null"], "minimum": 4, "default": None,
                     "description": "longest side of a box, cells of the level being clustered (null: no limit)"},
    "regions": {"type": "array", "default": [],
                "description": "static boxes refined to the finest level (besides the body), m",
                "items": {"type": "object", "additionalProperties": False, "required": ["lower", "upper"],
                          "properties": {"lower": {"type": "array", "items": {"type": "number"}, "minItems": 3,
                                                   "maxItems": 3, "description": "lower corner, m"},
                                         "upper": {"type": "array", "items": {"type": "number"}, "minItems": 3,
                                                   "maxItems": 3, "description": "upper corner, m"}}}},
    "min_box_size": {"type": "integer", "minimum": 1, "default": 2,
                     "description": "Berger-Rigoutsos never cuts a box into sides shorter than this, cells of "
                                    "the level being clustered (fewer, larger boxes: less ghost overhead)"},
}


@dataclass(frozen=True)
class RefinementConfig:
    levels: int = 0
    buffer_cells: int = 4
    efficiency: float = 0.7
    regrid_interval: int = 10
    regrid_fraction: float = 0.5
    vorticity_threshold: float | None = None
    vorticity_fraction: float | None = None
    max_box_size: int | None = None
    min_box_size: int = 2
    regions: tuple = ()

    @classmethod
    def from_case(cls, section: dict | None) -> "RefinementConfig":
        section = dict(section or {})
        unknown = set(section) - set(REFINEMENT_PROPERTIES)
        if unknown:
            raise ValueError(f"refinement: unknown key(s) {sorted(unknown)}; keys are {sorted(REFINEMENT_PROPERTIES)}")
        cfg = cls(**{k: section.get(k, spec["default"]) for k, spec in REFINEMENT_PROPERTIES.items()})
        cfg = cls(**{**cfg.__dict__, "regions": tuple(dict(r) for r in cfg.regions)})
        if cfg.levels < 0 or not 0 < cfg.efficiency <= 1 or cfg.buffer_cells < 0 or cfg.regrid_interval < 1:
            raise ValueError(f"refinement: invalid values {cfg}")
        return cfg


def regrid(cfg: RefinementConfig, lower, upper, base_cells, periodic, n_ranks: int, points,
           half_support: float = 1.5, vorticity_tags=None):
    """(hierarchy, leaves) around `points` (N, 3) [m]. half_support: the IB kernel's half-width in
    finest cells (1.5 roma3, 2 peskin4). vorticity_tags: optional callable level -> (m, 3) tags of that
    level (e.g. tagging.tag_vorticity on the current field), merged with the surface tags."""
    import numpy as np

    from .hierarchy import build_hierarchy
    from .leaves import LeafNumbering
    from .tagging import merge_tags, surface_tags

    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    base = np.asarray(base_cells, dtype=np.int64)
    tags = surface_tags(points, lower, (upper - lower) / base, base, cfg.levels, half_support, cfg.buffer_cells,
                        periodic=periodic)
    if vorticity_tags is not None and cfg.vorticity_threshold is not None:
        tags = [merge_tags(t, vorticity_tags(l)) for l, t in enumerate(tags)]
    h = build_hierarchy(lower, upper, base, tags, cfg.efficiency, periodic, n_ranks,
                        max_box_size=cfg.max_box_size, min_box_size=cfg.min_box_size)
    return h, LeafNumbering(h)

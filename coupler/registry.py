"""Which solvers exist for each role, found through the solver packages' own registries.

The coupler never imports solver numerics: a registry entry names, as "module:attribute" strings, the
solver's JSON schema, its optional semantic `check(case)`, its optional `effective(section)` (the values its
null defaults resolve to, as {dotted key: value}), its factory `build(context)` and optionally its
class (for capability checks before a launch); the schema (plain data) and the class are imported here, the
factory only in the solver's own process. `"serial": True` marks a solver that runs on exactly one rank.
"""
from __future__ import annotations

import importlib


def _entries(role: str) -> dict[str, dict]:
    return importlib.import_module(f"{role}_solver.registry").SOLVERS


def _resolve(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def solver_names(role: str) -> list[str]:
    return sorted(_entries(role))


def solver_schema(role: str, name: str) -> dict:
    return _resolve(_entries(role)[name]["schema"])


def solver_is_serial(role: str, name: str) -> bool:
    return bool(_entries(role)[name].get("serial", False))


def solver_check(role: str, name: str, case) -> None:
    """Run the solver's optional semantic check (raises coupler.case.CaseInputError)."""
    ref = _entries(role)[name].get("check")
    if ref:
        module, _, attr = ref.partition(":")
        check = getattr(importlib.import_module(module), attr, None)
        if check is not None:
            check(case)


def solver_effective(role: str, name: str, section: dict) -> dict:
    """{dotted key within the section: value used} for keys whose null default the solver resolves from
    other keys; {} for solvers without an `effective` entry or an unknown solver."""
    ref = _entries(role).get(name, {}).get("effective")
    return _resolve(ref)(section) if ref else {}


def solver_class(role: str, name: str):
    """The solver's class if its entry names one ("class"), for capability checks before launch (e.g.
    `supports_added_mass`); None otherwise (the check then happens in the solver's process)."""
    ref = _entries(role)[name].get("class")
    return _resolve(ref) if ref else None


def solver_factory(role: str, name: str):
    return _resolve(_entries(role)[name]["build"])

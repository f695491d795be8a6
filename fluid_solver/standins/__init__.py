"""Analytic fluid stand-ins: loads from the interface kinematics alone (docs/design.md §3)."""

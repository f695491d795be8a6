"""Analytic fluid stand-ins: loads from the interface kinematics alone (DESIGN §3)."""

"""Simple structures of the same interface as the beam solver, to verify the fluid and the coupler."""

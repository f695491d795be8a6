"""Pluck-test analysis of a results folder: FRFs, modal identification (frequency, damping, confidence),
frequency table and plots. Entry point: `run(results_dir, compare=None) -> dict` (`fsi postprocess`)."""
from .pipeline import run, table

__all__ = ["run", "table"]

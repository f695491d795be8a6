"""What a benchmark sets before numpy and PETSc load: one thread per rank (ranks use the cores) and, on
Debian 12, the PETSC_DIR its petsc4py needs (any petsc3.* real build)."""
from __future__ import annotations

import glob
import os


def prepare() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    builds = sorted(glob.glob("/usr/lib/petscdir/petsc3.*/*-real"))
    if "PETSC_DIR" not in os.environ and builds:
        os.environ["PETSC_DIR"] = builds[0]

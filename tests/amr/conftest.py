"""AMR tests: PETSc needs PETSC_DIR on Debian before petsc4py is imported; one thread per process."""
import glob
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "PETSC_DIR" not in os.environ:
    _dirs = sorted(glob.glob("/usr/lib/petscdir/petsc3.*/*-real"))
    if _dirs:
        os.environ["PETSC_DIR"] = _dirs[0]

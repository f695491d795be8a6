#!/usr/bin/env bash
# Set up fsi-cosim on a Debian 12/13 machine: Debian's numerical stack, a venv that sees it, the project.
# Fast no-op when already done. Called by `make bootstrap` (and so by `make demo` / `make test`).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
STAMP=$VENV/.bootstrap-stamp
# Debian packages the project needs (the same names on Debian 12 and 13).
PACKAGES=(python3 python3-venv python3-pip python3-setuptools python3-numpy python3-scipy python3-petsc4py
          python3-mpi4py python3-h5py python3-meshio python3-yaml python3-jsonschema python3-matplotlib
          python3-pytest openmpi-bin
          python3-paraview hdf5-tools)   # the tests open the outputs with ParaView's readers and h5dump

want_stamp=$(cat pyproject.toml tools/bootstrap.sh | sha256sum | cut -c1-16)
if [[ -f $STAMP && "$(cat "$STAMP")" == "$want_stamp" && -x $VENV/bin/fsi ]]; then
    exit 0
fi

missing=()
for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "bootstrap: installing Debian packages: ${missing[*]}"
    if [[ $(id -u) -eq 0 ]]; then SUDO=(); elif command -v sudo >/dev/null; then SUDO=(sudo); else
        echo "bootstrap: need root (or sudo) to install: ${missing[*]}" >&2; exit 1; fi
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# PETSc's directory, whatever version Debian ships (petsc3.18 on Debian 12, newer on 13).
PETSC_DIR_FOUND=$(ls -d /usr/lib/petscdir/petsc3.*/*-real 2>/dev/null | sort -V | tail -n 1 || true)
if [[ -z $PETSC_DIR_FOUND ]]; then echo "bootstrap: no PETSc under /usr/lib/petscdir" >&2; exit 1; fi

# The venv must come from Debian's interpreter (petsc4py and mpi4py are built for it).
if [[ ! -x $VENV/bin/python ]] || ! $VENV/bin/python -c "import sys; sys.exit(sys.base_prefix != '/usr')"; then
    rm -rf "$VENV"
    /usr/bin/python3 -m venv --system-site-packages "$VENV"
fi
SITE=$($VENV/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
# Every interpreter of the venv (including MPI ranks and tests) gets PETSC_DIR unless the user set one.
echo "import os; os.environ.setdefault('PETSC_DIR', '$PETSC_DIR_FOUND')" > "$SITE/fsi_cosim_petsc_dir.pth"
# Install the project itself: editable, no dependencies from PyPI (never replace Debian's numpy), offline.
PIP_DISABLE_PIP_VERSION_CHECK=1 $VENV/bin/python -m pip install -q --no-deps --no-build-isolation --no-index -e .
$VENV/bin/python - <<'PY'
import numpy, scipy, h5py, meshio, yaml, jsonschema, matplotlib, mpi4py
from petsc4py import PETSc
print(f"bootstrap: ok (numpy {numpy.__version__}, PETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}, "
      f"mpi4py {mpi4py.__version__})")
PY
echo "$want_stamp" > "$STAMP"

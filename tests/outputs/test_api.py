"""The Python API (fsi_cosim): the README's example runs as written, the in-process run equals the MPMD
one, and mistakes raise CaseError / RunFailed."""
from __future__ import annotations

import re
import subprocess

import h5py
import numpy as np
import pytest

import fsi_cosim
from tests.conftest import OSCILLATOR_CASE, PYTHON, REPO, clean_env

pytestmark = pytest.mark.mpi


def readme_example() -> str:
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_example_runs(tmp_path):
    # as written, in a scratch folder that sees the repository's cases/ (the example writes results/ there)
    (tmp_path / "cases").symlink_to(REPO / "cases")
    proc = subprocess.run([PYTHON, "-c", readme_example()], cwd=tmp_path, env=clean_env(), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "m (200, 3)" in proc.stdout and "fluid (strip_theory) f [Hz]" in proc.stdout
    mpmd, inproc = tmp_path / "results" / "api_cantilever", tmp_path / "results" / "api_cantilever_inprocess"
    with h5py.File(mpmd / "history.h5") as a, h5py.File(inproc / "history.h5") as b:
        names = []
        a.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        assert "static/probes/tip/displacement" in names
        for name in names:
            assert np.array_equal(a[name][...], b[name][...]), name            # bit for bit
            assert a[name].attrs["units"] == b[name].attrs["units"]
    for folder in (mpmd, inproc):
        assert (folder / "convergence.png").is_file() and (folder / "summary.json").is_file()
    assert (tmp_path / "results" / "api_cantilever_modes" / "modes.vtu").is_file()
    assert (tmp_path / "results" / "api_cantilever_modes" / "wet_modes.json").is_file()
    assert "[2.5621" in proc.stdout                                    # the case file's expected wet value
    assert (mpmd / "frequencies.json").is_file()


def test_mistakes(write_case, tmp_path):
    path = write_case(OSCILLATOR_CASE)
    with pytest.raises(fsi_cosim.CaseError, match="time.dt"):
        fsi_cosim.load_case(path, {"time.dt": -1.0})
    case = fsi_cosim.load_case(path, ["fluid.ranks=2"])
    with pytest.raises(fsi_cosim.CaseError, match="fluid.ranks"):
        fsi_cosim.run(case, tmp_path / "two", in_process=True)
    failing = fsi_cosim.load_case(path, {"coupling.max_iterations": 2, "coupling.on_max_iterations": "abort"})
    with pytest.raises(fsi_cosim.RunFailed, match="did not converge") as info:
        fsi_cosim.run(failing, tmp_path / "fails", quiet=True)
    assert info.value.exit_code == 1 and fsi_cosim.Results(info.value.results).summary["status"] == "failed"

"""The command line for users: `fsi --version`, an example and the exit codes in every --help, and exit 2
with a message (never a traceback, nothing written) for a user's mistakes."""
from __future__ import annotations

import shlex

import numpy as np
import pytest

from coupler.cli import EXAMPLES, build_parser, version
from coupler.history import History
from tests.conftest import REPO, run_fsi

CANTILEVER = REPO / "cases" / "verification" / "cantilever_strip_theory.yaml"


def test_version():
    proc = run_fsi("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"fsi (fsi-cosim) {version()}"
    assert version()[0].isdigit()


@pytest.mark.parametrize("command", [None, *EXAMPLES])
def test_help_has_an_example_and_the_exit_codes(command):
    proc = run_fsi(*([command] if command else []), "--help")
    assert proc.returncode == 0, proc.stderr
    assert "exit codes: 0 success, 2 invalid input" in proc.stdout and "1 the run failed" in proc.stdout
    examples = [EXAMPLES[command]] if command else list(EXAMPLES.values())
    for example in examples:
        assert example in proc.stdout
        words = shlex.split(example)[1:]
        build_parser().parse_args(words)                      # the example is a valid command line
        cases = [w for w in words if w.endswith(".yaml")]
        assert all((REPO / c).is_file() for c in cases), cases


def no_traceback(proc, *phrases):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("fsi")
    for phrase in phrases:
        assert phrase in proc.stderr, proc.stderr


def test_surface_into_a_missing_folder(tmp_path):
    no_traceback(run_fsi("surface", CANTILEVER, "-o", "nodir/s.stl", cwd=tmp_path), "nodir/s.stl", "no folder nodir")
    assert not (tmp_path / "nodir").exists()


def test_modes_into_an_unwritable_place(tmp_path):
    (tmp_path / "file").write_text("")
    no_traceback(run_fsi("modes", CANTILEVER, "--output", tmp_path / "file" / "modes"), str(tmp_path / "file"))


def test_postprocess_of_a_flow_only_run(tmp_path):
    history = History(tmp_path / "history.h5")            # what a flow-only run records: fluid probes
    for k in range(1, 11):
        history.append({"time": np.array(0.1 * k), "coupling/iterations": np.array(1),
                        "fluid/probes/p/velocity": np.zeros(3), "fluid/probes/p/pressure": np.array(1.0)})
    history.close()
    no_traceback(run_fsi("postprocess", tmp_path), "no /probes/<name>/displacement", "analyses probe displacements")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["history.csv", "history.h5"]      # nothing written


def test_postprocess_of_a_damaged_history(tmp_path):
    (tmp_path / "history.h5").write_text("not HDF5")
    no_traceback(run_fsi("postprocess", tmp_path), "history.h5")


@pytest.mark.parametrize("args", [["postprocess", ".", "--band", "-2"], ["surface", str(CANTILEVER), "-o", "s.stl",
                                                                         "--spacing", "0"]])
def test_non_positive_numbers(args, tmp_path):
    proc = run_fsi(*args, cwd=tmp_path)
    assert proc.returncode == 2 and "is not a positive number" in proc.stderr and "Traceback" not in proc.stderr

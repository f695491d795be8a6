"""Hostile or broken case files (issue 16): refused with exit 2 in well under a second with bounded memory
(nesting depth, size and alias-expansion limits), and numbers that would overflow refused at validation."""
from __future__ import annotations

import time
import tracemalloc

import pytest

from coupler.case import MAX_CASE_BYTES, CaseError, load_case
from tests.conftest import OSCILLATOR_CASE, run_fsi

ALIAS_BOMB = "".join(
    f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9 if prev else ['"lol"'] * 9) + "]\n"
    for prev, name in zip([None, *"abcdefgh"], "abcdefghi")) + OSCILLATOR_CASE

HOSTILE = {
    # (text, substrings of the message)
    "deep_flow": ("a: " + "[" * 500 + "]" * 500 + "\n", ["case.yaml:1", "nesting deeper than"]),
    "deep_block": ("a:" + "".join("\n" + " " * (2 * i + 2) + "k:" for i in range(500)) + " 1\n",
                   ["case.yaml:33", "nesting deeper than"]),
    "alias_bomb": (ALIAS_BOMB, ["case.yaml:", "aliases", "expand to more than"]),
    "huge_file": ("description: '" + "x" * (MAX_CASE_BYTES + 10) + "'\n" + OSCILLATOR_CASE, ["larger than"]),
    "many_nodes": ("pad: [" + ",".join(["1"] * 200_000) + "]\n" + OSCILLATOR_CASE, ["case.yaml:1", "YAML nodes"]),
    "overflowing_float": (OSCILLATOR_CASE.replace("stiffness: 2900.0", "stiffness: 1.0e308"),
                          ["case.yaml:15", "structure.stiffness", "too large"]),
    "overflowing_int": (OSCILLATOR_CASE.replace("stiffness: 2900.0", "stiffness: 1" + "0" * 400),
                        ["case.yaml:15", "structure.stiffness", "integer of 401 digits", "too large"]),
    "infinite": (OSCILLATOR_CASE.replace("stiffness: 2900.0", "stiffness: 1e400"),
                 ["case.yaml:15", "structure.stiffness", "NaN or infinity"]),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_case_is_refused_fast_with_bounded_memory(name, write_case):
    text, expected = HOSTILE[name]
    path = write_case(text)
    tracemalloc.start()
    t0 = time.monotonic()
    with pytest.raises(CaseError) as err:
        load_case(path)
    elapsed = time.monotonic() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    for part in expected:
        assert part in str(err.value), (part, str(err.value))
    assert elapsed < 1.0, elapsed
    # the file's text and the parser's buffers, nothing that grows with an expansion
    assert peak < 8 * len(text.encode()) + (20 << 20), peak


@pytest.mark.parametrize("name", ["deep_flow", "alias_bomb", "overflowing_float"])
def test_hostile_case_through_the_cli(name, write_case):
    path = write_case(HOSTILE[name][0])
    proc = run_fsi("validate", path, timeout=30)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and HOSTILE[name][1][-1] in proc.stderr


def test_overflowing_override_is_refused(write_case):
    path = write_case(OSCILLATOR_CASE)
    with pytest.raises(CaseError, match=r"--set structure.stiffness=.*too large"):
        load_case(path, ["structure.stiffness=1e200"])
    with pytest.raises(CaseError, match="nesting deeper"):
        load_case(path, ["description=" + "[" * 100 + "]" * 100])
    # ordinary magnitudes still pass: a steel modulus, a tiny tolerance
    case = load_case(path, ["structure.stiffness=2.1e11", "coupling.convergence.0.relative=1e-15"])
    assert case["structure"]["stiffness"] == 2.1e11

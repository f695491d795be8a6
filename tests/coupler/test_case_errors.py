"""Malformed case files: exit code 2, a message naming file, line and key, no traceback, no side effect."""
from __future__ import annotations

import pytest

from coupler.case import CaseError, load_case
from tests.conftest import OSCILLATOR_CASE, run_fsi


def mutate(old: str, new: str) -> str:
    assert old in OSCILLATOR_CASE, old
    return OSCILLATOR_CASE.replace(old, new)


# (case text, substrings the message must contain)
MALFORMED = {
    "yaml_syntax": (mutate("time: {dt: 0.005, end: 0.1}", "time: {dt: 0.005, end: 0.1"), ["case.yaml:", "YAML error"]),
    "unknown_top_key": (OSCILLATOR_CASE + "tme: 3\n", ["case.yaml:18", "unknown key 'tme'", "did you mean 'time'"]),
    "misspelt_nested_key": (mutate("initial_relaxation", "initial_relaxaton"),
                            ["case.yaml:5", "coupling.acceleration", "did you mean 'initial_relaxation'"]),
    "wrong_type": (mutate("mass: 7.3", "mass: heavy"), ["case.yaml:14", "structure.mass", "expected number"]),
    "out_of_range": (mutate("dt: 0.005", "dt: -0.005"), ["case.yaml:2", "time.dt", "minimum"]),
    "nan_value": (mutate("stiffness: 2900.0", "stiffness: .nan"), ["case.yaml:15", "structure.stiffness", "NaN"]),
    "unknown_solver": (mutate("solver: added_mass", "solver: added_mas"),
                       ["case.yaml:10", "fluid.solver", "unknown solver 'added_mas'", "did you mean 'added_mass'"]),
    "unknown_enum": (mutate("method: aitken", "method: aitkin"),
                     ["case.yaml:5", "coupling.acceleration.method", "did you mean 'aitken'"]),
    "missing_required": (mutate("  mass: 7.3\n", ""), ["structure.mass", "required key is missing"]),
    "python_tag": (mutate("case: osc", "case: !!python/object/apply:os.system ['echo pwned']"),
                   ["case.yaml:1", "YAML error", "no tags that build Python objects"]),
    "duplicate_key": (OSCILLATOR_CASE.replace("  mass: 7.3\n", "  mass: 7.3\n  mass: 8.0\n"),
                      ["case.yaml:15", "duplicate key 'mass'", "first at line 14"]),
    "not_a_mapping": ("- just\n- a list\n", ["case.yaml:1", "expected a mapping"]),
    "end_before_dt": (mutate("end: 0.1", "end: 0.001"), ["time.end", "shorter than one step"]),
    "bad_convergence_data": (mutate("data: force", "data: forces"), ["coupling.convergence[0].data", "did you mean 'force'"]),
    "measure_without_limit": (mutate("{data: force, relative: 1.0e-7}", "{data: force}"),
                              ["coupling.convergence[0]", "case.yaml:7"]),
    "empty_file": ("", ["case.yaml:1", "empty"]),
    "key_of_another_acceleration_method": (
        mutate("{method: aitken, initial_relaxation: 0.5}", "{method: aitken, initial_relaxation: 0.5, filter: qr1}"),
        ["case.yaml:5", "coupling.acceleration.filter", "does not apply to acceleration method 'aitken'"]),
    "initial_jacobian_without_step_response": (
        mutate("{method: aitken, initial_relaxation: 0.5}", "{method: iqn-ils, initial_jacobian: added_mass}")
        .replace(OSCILLATOR_CASE[OSCILLATOR_CASE.index("structure:"):OSCILLATOR_CASE.index("output:")],
                 "structure:\n  solver: prescribed\n  geometry: {points: [[0, 0, 0], [1, 0, 0]], element_length: 0.5}\n"
                 "  section: {outer_diameter: 0.1}\n  motion: {amplitude: [0.001, 0, 0], frequency: 1.0}\n"),
        ["case.yaml:5", "coupling.acceleration.initial_jacobian", "structure solver 'prescribed' has none"]),
    "added_mass_predictor_without_jacobian": (
        mutate("{method: aitken, initial_relaxation: 0.5}", "{method: aitken, initial_relaxation: 0.5}\n  predictor: added_mass"),
        ["coupling.predictor", "initial_jacobian: added_mass"]),
    "serial_structure_on_two_ranks": (mutate("  solver: oscillator\n", "  solver: oscillator\n  ranks: 2\n"),
                                      ["case.yaml:14", "structure.ranks", "exactly 1 rank"]),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_case_is_rejected_cleanly(name, write_case, tmp_path):
    text, expected = MALFORMED[name]
    path = write_case(text)
    out = tmp_path / "results"
    proc = run_fsi("run", path, "--output", out, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    for fragment in expected:
        assert fragment in proc.stderr, (fragment, proc.stderr)
    assert not out.exists(), "an invalid case must not create its results folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.yaml"], "nothing else may be written"


def test_missing_file(tmp_path):
    proc = run_fsi("validate", tmp_path / "nope.yaml")
    assert proc.returncode == 2
    assert "nope.yaml: no such case file" in proc.stderr and "Traceback" not in proc.stderr


def test_override_is_validated_and_named(write_case):
    path = write_case(OSCILLATOR_CASE)
    proc = run_fsi("validate", path, "--set", "coupling.max_iterations=0")
    assert proc.returncode == 2
    assert "--set coupling.max_iterations=0" in proc.stderr and "minimum" in proc.stderr
    proc = run_fsi("validate", path, "--set", "structure.masss=3")
    assert proc.returncode == 2 and "did you mean 'mass'" in proc.stderr


def test_override_applies_and_defaults_fill(write_case):
    path = write_case(OSCILLATOR_CASE)
    case = load_case(path, ["structure.mass=9.5", "coupling.convergence.0.relative=1e-3",
                            "output.postprocess=true"])
    assert case["structure"]["mass"] == 9.5
    assert case["coupling"]["convergence"][0] == {"data": "force", "relative": 1e-3}
    assert case["output"]["postprocess"] is True
    assert case["coupling"]["predictor"] == "linear"            # default filled in
    assert case["fluid"]["density"] == 1025.0                   # role-common default
    assert case.overrides["structure.mass"] == 9.5


def test_resolved_case_round_trips(write_case, tmp_path):
    case = load_case(write_case(OSCILLATOR_CASE))
    resolved = tmp_path / "resolved.yaml"
    resolved.write_text(case.dump())
    again = load_case(resolved)
    assert again.data == case.data


def test_error_object_carries_key_path(write_case):
    with pytest.raises(CaseError) as info:
        load_case(write_case(mutate("stiffness: 2900.0", "stiffness: -1.0")))
    assert info.value.key_path[:2] == ("structure", "stiffness")


def test_acceleration_sections_hold_their_own_method_keys_only(write_case):
    """The resolved case carries the defaults of the chosen method and no other method's keys."""
    aitken = load_case(write_case(OSCILLATOR_CASE))["coupling"]["acceleration"]
    assert aitken == {"method": "aitken", "initial_relaxation": 0.5}
    iqn = load_case(write_case(mutate("{method: aitken, initial_relaxation: 0.5}",
                                      "{method: iqn-ils, initial_jacobian: none}")))["coupling"]["acceleration"]
    assert iqn == {"method": "iqn-ils", "initial_jacobian": "none", "initial_relaxation": 0.5, "reused_steps": 8,
                   "filter": "qr2", "filter_limit": 1.0e-3, "added_mass_modes": 40}
    bare = load_case(write_case(mutate("  acceleration: {method: aitken, initial_relaxation: 0.5}\n", "")))
    assert bare["coupling"]["acceleration"] == {"method": "aitken", "initial_relaxation": 0.5}

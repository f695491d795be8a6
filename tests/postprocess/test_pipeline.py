"""postprocess.run on synthetic results folders (docs/design.md §5 layout): files, contents, table, plots."""
import json

import h5py
import numpy as np
import pytest

from postprocess import run, synthetic as syn, table

PAIR_MODES = [syn.SEED_LIKE_MODES[i] for i in (0, 1, 4, 6, 7)]   # 0.45, 1.01, 1.67, 2.21, 2.23 Hz
SPOOL_CASE = {"case": "spool_pluck", "fluid": {"solver": "navier_stokes"},
              "structure": {"solver": "timoshenko", "section": {"outer_diameter": 0.27305}}}
VACUUM_MODES = {"frequencies_hz": [0.55, 1.2, 2.0, 2.6, 2.65],
                "modes": [{"frequency_hz": f, "dominant_direction": d}
                          for f, d in zip([0.55, 1.2, 2.0, 2.6, 2.65], "yxyyz")]}


@pytest.fixture(scope="module")
def spool_folder(tmp_path_factory):
    # two probes (the second sees three of the modes), one [F, F, F] pluck, 5 s, 0.1 % noise
    rec = syn.pluck_record({"probe": PAIR_MODES, "probe2": PAIR_MODES[:3]}, record_s=5.0, noise_ratio=1e-3)
    return syn.write_results_folder(tmp_path_factory.mktemp("spool"), rec, SPOOL_CASE, VACUUM_MODES,
                                    with_interface_force=True)


@pytest.fixture(scope="module")
def strip_folder(tmp_path_factory):
    # the "strip theory" comparison run: same structure, every mode 2 % higher
    modes = [syn.SyntheticMode(1.02 * m.frequency_hz, m.damping_ratio, m.shape) for m in PAIR_MODES]
    rec = syn.pluck_record({"probe": modes}, record_s=5.0, noise_ratio=1e-3, seed=5)
    case = dict(SPOOL_CASE, fluid={"solver": "strip_theory"})
    return syn.write_results_folder(tmp_path_factory.mktemp("strip"), rec, case)


@pytest.fixture(scope="module")
def spool_result(spool_folder, strip_folder):
    return run(spool_folder, compare=strip_folder)


def test_files_written(spool_folder, spool_result):
    for name in ("frequencies.json", "frequencies.md", "frf.png", "displacement.png"):
        path = spool_folder / name
        assert path.is_file() and path.stat().st_size > 500, name   # not empty: a table or an image
    assert set(spool_result["files"]) == {"frequencies.json", "frequencies.md", "frf.png", "displacement.png"}


def test_frequencies_json_contract(spool_folder):
    doc = json.loads((spool_folder / "frequencies.json").read_text())
    assert set(doc["probes"]) == {"probe", "probe2"}
    modes = doc["probes"]["probe"]["modes"]
    assert len(modes) == len(PAIR_MODES)
    for true, mode in zip(PAIR_MODES, modes):
        # same 0.1 % / 10 % acceptance limits as the identification tests
        assert mode["frequency_hz"] == pytest.approx(true.frequency_hz, rel=1e-3)
        assert mode["damping_ratio"] == pytest.approx(true.damping_ratio, rel=0.1)
        assert mode["direction"] in ("x", "y", "z")
        assert mode["confidence"] in ("high", "medium", "low")
        assert mode["frequency_std_hz"] > 0 and mode["damping_ratio_std"] > 0
    assert len(doc["probes"]["probe2"]["modes"]) == 3
    # structure-level list: probe2's modes merged with probe's, not duplicated
    assert len(doc["modes"]) == len(PAIR_MODES)
    assert doc["modes"][0]["seen_by_probes"] == ["probe", "probe2"]
    # FFT peak picking is reported per probe and load direction, on the 0.2 Hz grid
    frf = doc["probes"]["probe"]["frf"]
    assert [(f["response_direction"], f["load_direction"]) for f in frf] == [("x", "x=y=z"), ("y", "x=y=z"), ("z", "x=y=z")]
    peaks = [p for f in frf for p in f["fft_peaks_hz"]]
    assert peaks and all(abs(p / 0.2 - round(p / 0.2)) < 1e-9 for p in peaks)
    assert doc["fft_bin_hz"] == pytest.approx(0.2)
    assert doc["excitation"] == "impulse"


def test_table_columns(spool_folder, spool_result):
    text = spool_result["table"]
    md = (spool_folder / "frequencies.md").read_text()
    assert "vacuum f [Hz]" in text and "strip theory f [Hz]" in text and "fluid (navier_stokes)" in text
    first = next(line for line in md.splitlines() if line.startswith("| 1 |")).split("|")
    # mode 1: vacuum 0.55, fluid 0.45, ratio 0.818, strip theory 0.459 (2 % higher), 1.020
    cells = [c.strip() for c in first[1:-1]]
    assert cells[1] == "0.550" and cells[2] == "0.4500" and cells[3] == "0.818"
    assert cells[-2] == "0.4590" and cells[-1] == "1.020"
    assert table(spool_folder).splitlines()[0].startswith("mode")


def test_vacuum_run_without_modes_json(tmp_path):
    # a run with fluid "none" (structure in vacuum): same analysis, labelled as vacuum, no modes.json
    rec = syn.pluck_record({"probe": PAIR_MODES[:2]}, record_s=5.0, noise_ratio=1e-3)
    folder = syn.write_results_folder(tmp_path, rec, dict(SPOOL_CASE, fluid={"solver": "none"}))
    result = run(folder)
    assert "vacuum (fluid: none) f [Hz]" in result["table"]
    assert [round(m["frequency_hz"], 2) for m in result["probes"]["probe"]["modes"]] == [0.45, 1.01]


def test_free_decay_without_loads(tmp_path):
    # the oscillator stand-in: probe "body", no /loads, released from 10 mm, f = √(k/m)/2π
    mass, stiffness = 7.3, 2900.0
    f_n = np.sqrt(stiffness / mass) / (2 * np.pi)
    t = 0.005 * np.arange(1, 1201)
    x = syn.free_decay(t, [syn.SyntheticMode(f_n, 0.02, (1.0, 0.0, 0.0))], [0.01])
    with h5py.File(tmp_path / "history.h5", "w") as h5:
        h5["time"] = t
        h5["probes/body/displacement"] = x
    result = run(tmp_path)
    body = result["probes"]["body"]
    assert body["excitation"] == "free_decay" and "no FRF" in body["note"]
    assert body["frf"] == []
    assert len(body["modes"]) == 1
    assert body["modes"][0]["frequency_hz"] == pytest.approx(f_n, rel=1e-6)   # noise-free: exact fit
    assert body["modes"][0]["damping_ratio"] == pytest.approx(0.02, rel=1e-4)
    assert (tmp_path / "frf.png").is_file() and (tmp_path / "displacement.png").is_file()
    assert "u [m]" not in result["table"]   # no case.yaml: the table still renders


def test_missing_history_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="history.h5"):
        run(tmp_path)


def test_joint_fit_of_probes_sharpens_the_structure_modes(tmp_path):
    # the 11 seed-like modes at 0.1 % noise from 5 s: one probe alone misses the 0.1 % limit for the
    # weakest member of the 1.01/1.09/1.12 Hz triplet with this noise seed (0.115 %); a second probe
    # with other mode shapes, fitted jointly (the poles are global), brings every mode within the limits
    from postprocess.analysis import analyse
    second = [syn.SyntheticMode(m.frequency_hz, m.damping_ratio, (m.shape[2], m.shape[0], m.shape[1]))
              for m in syn.SEED_LIKE_MODES]
    rec = syn.pluck_record({"a": syn.SEED_LIKE_MODES, "b": second}, record_s=5.0, noise_ratio=1e-3, seed=1)
    analysis = analyse(syn.write_results_folder(tmp_path, rec))

    def worst(found):
        errs = [min(abs(f / m.frequency_hz - 1) for f in found) for m in syn.SEED_LIKE_MODES]
        return max(errs)

    joint = [m["frequency_hz"] for m in analysis.modes]
    single = [m.frequency_hz for m in analysis.probes["a"].identification.modes]
    assert len(joint) == 11 and all(m["fit"] == "joint fit of all probes" for m in analysis.modes)
    assert worst(joint) <= 1e-3 < worst(single)
    for true in syn.SEED_LIKE_MODES:
        mode = min(analysis.modes, key=lambda m: abs(m["frequency_hz"] - true.frequency_hz))
        assert abs(mode["damping_ratio"] / true.damping_ratio - 1) <= 0.10


def test_sustained_load_gives_frf_only(tmp_path):
    # a harmonic load still acting at the end of the record: no free response to fit, so no modes, but
    # the FRF and the plots are still produced and the note says why
    t = 0.005 * np.arange(1, 1001)
    force = np.outer(np.sin(2 * np.pi * 0.8 * t), [1e3, 0.0, 0.0])
    mode = syn.SyntheticMode(1.0, 0.02, (1.0, 0.0, 0.0))
    omega = 2 * np.pi
    # steady-state response of the unit-modal-mass oscillator, enough for the pipeline's bookkeeping
    h = 1.0 / (omega**2 - (2 * np.pi * 0.8) ** 2 + 2j * mode.damping_ratio * omega * 2 * np.pi * 0.8)
    disp = np.outer(np.imag(h * np.exp(2j * np.pi * 0.8 * t)) * 1e3, [1.0, 0.0, 0.0])
    with h5py.File(tmp_path / "history.h5", "w") as h5:
        h5["time"] = t
        h5["probes/p/displacement"] = disp
        h5["loads/shaker"] = force
    result = run(tmp_path)
    probe = result["probes"]["p"]
    assert result["excitation"] == "sustained" and probe["modes"] == [] and "FRF only" in probe["note"]
    assert [f["load_direction"] for f in probe["frf"]] == ["x", "x", "x"]
    assert (tmp_path / "frf.png").is_file()


def test_crashed_run_history(tmp_path):
    # a failed run: the last row is NaN (the step in progress) and one dataset is a row longer; the rows
    # before are analysed as usual
    rec = syn.pluck_record({"probe": PAIR_MODES[:2]}, record_s=5.0, noise_ratio=1e-3)
    rec.displacement_m["probe"][-1] = np.nan
    rec.loads_n["pluck"] = np.vstack([rec.loads_n["pluck"], np.zeros((1, 3))])
    result = run(syn.write_results_folder(tmp_path, rec, SPOOL_CASE))
    assert result["record_length_s"] == pytest.approx(5.0 - 0.005)
    assert [round(m["frequency_hz"], 2) for m in result["modes"]] == [0.45, 1.01]


def test_too_short_record_is_reported(tmp_path):
    rec = syn.pluck_record({"probe": PAIR_MODES[:2]}, record_s=0.05)
    result = run(syn.write_results_folder(tmp_path, rec))
    assert result["modes"] == []
    assert any("too short" in w for w in result["warnings"])


def test_unresolved_close_vacuum_pair_is_warned(tmp_path):
    # two modes with the same shape 0.1 % apart from a 5 s record: the data look like one mode (no
    # evidence for a second), so only modes.json can tell; the table and frequencies.json warn
    modes = [syn.SyntheticMode(1.0, 0.01, (0.3, 1.0, 0.2)), syn.SyntheticMode(2.000, 0.01, (0.3, 1.0, 0.3)),
             syn.SyntheticMode(2.002, 0.01, (0.3, 1.0, 0.3))]
    rec = syn.pluck_record({"probe": modes}, record_s=5.0, noise_ratio=1e-3)
    vacuum = {"frequencies_hz": [1.2, 2.4, 2.403], "modes": [{"frequency_hz": f, "dominant_direction": "y"}
                                                           for f in (1.2, 2.4, 2.403)]}
    result = run(syn.write_results_folder(tmp_path, rec, SPOOL_CASE, vacuum))
    assert len(result["modes"]) == 2
    assert any("2.400 and 2.403 Hz" in w and "may not separate" in w for w in result["warnings"])
    assert "may not separate" in result["table"]


def _wet_modes_file(folder, solver, ratio):
    """A wet_modes.json of `fsi modes --wet` whose every mode is `ratio` x its vacuum mode."""
    vacuum = VACUUM_MODES["frequencies_hz"]
    doc = {"frequencies_hz": [ratio * f for f in vacuum], "vacuum_frequencies_hz": vacuum,
           "modes": [{"frequency_hz": ratio * f, "vacuum_mode": k + 1} for k, f in enumerate(vacuum)],
           "fluid": {"solver": solver}}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "wet_modes.json").write_text(json.dumps(doc))
    return folder


def test_table_3_layout_with_strip_theory_and_navier_stokes_wet_modes(spool_folder, tmp_path):
    # the seed's Table 3: vacuum | strip theory (DNV) | wet eigen-analysis | this run, two wet column groups
    strip = _wet_modes_file(tmp_path / "strip", "strip_theory", 0.83)
    ns = _wet_modes_file(tmp_path / "ns", "navier_stokes", 0.82)
    out = run(spool_folder, wet=[strip, ns])
    header = out["table"].splitlines()[0]
    assert "strip theory (DNV) f [Hz]" in header and "wet eigen (navier_stokes) f [Hz]" in header
    md = (spool_folder / "frequencies.md").read_text()
    first = next(line for line in md.splitlines() if line.startswith("| 1 |"))
    cells = [c.strip() for c in first.strip("|").split("|")]
    names = [c.strip() for c in md.splitlines()[2].strip("|").split("|")]
    assert float(cells[names.index("strip theory (DNV) f [Hz]")]) == pytest.approx(0.83 * 0.55, abs=1e-4)
    assert float(cells[names.index("wet eigen (navier_stokes) / vacuum")]) == pytest.approx(0.82, abs=1e-3)
    doc = json.loads((spool_folder / "frequencies.json").read_text())
    assert [w["fluid"] for w in doc["wet_modes"]] == ["strip_theory", "navier_stokes"]


def test_cli_takes_several_compare_arguments(spool_folder, tmp_path, capsys):
    from coupler.cli import main

    strip = _wet_modes_file(tmp_path / "strip", "strip_theory", 0.83)
    ns = _wet_modes_file(tmp_path / "ns", "navier_stokes", 0.82)
    assert main(["postprocess", str(spool_folder), "--compare", str(strip), "--compare", str(ns)]) == 0
    printed = capsys.readouterr().out
    assert "strip theory (DNV) / vacuum" in printed and "this run / wet eigen (navier_stokes)" in printed
    # two run folders cannot both fill the one comparison column
    assert main(["postprocess", str(spool_folder), "--compare", str(spool_folder),
                 "--compare", str(spool_folder)]) == 2

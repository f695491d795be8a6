"""benchmarks/pressure_solve.py --amr on a tiny base, in-process: fields finite, the composite solve converged.
No timing is asserted (the machine is shared)."""
import importlib.util
import json
import math
import pathlib

_path = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "pressure_solve.py"
_spec = importlib.util.spec_from_file_location("pressure_solve_bench", _path)
pressure_solve = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pressure_solve)


def test_amr_mode_prints_finite_fields_and_converges(capsys):
    rtol = 1e-8
    out = pressure_solve.main(["--amr", "--base", "16", "8", "4", "--levels", "2", "--repeat", "1",
                               "--rtol", str(rtol), "--json"])
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["unknowns"] == out["unknowns"] and printed["iterations"] == out["iterations"]
    ref = printed["reference"]
    for value in (printed["per_unknown_s"], printed["solve_s"], printed["ratio_to_reference"],
                  printed["mg_levels_s"], printed["pc_setup_s"], ref["per_unknown_s"], ref["solve_s"]):
        assert math.isfinite(value) and value > 0
    assert printed["unknowns"] > 16 * 8 * 4 and len(printed["cells_per_level"]) == 3
    assert printed["converged_reason"] > 0 and 0 < printed["iterations"] <= 20
    assert printed["relative_residual"] < rtol            # true residual ||b - A x|| / ||b||, zero guess
    assert printed["mac_vs_poisson"] < 1e-12              # -sum D_flux G = CompositePoisson
    assert printed["options"]["ksp_type"] == "fgmres" and printed["smoother"] == "richardson/sor"
    assert ref["iterations"] > 0 and abs(ref["unknowns"] / printed["unknowns"] - 1) < 0.5


def test_amr_function_with_bcgs():
    out = pressure_solve.amr((16, 8, 4), 2, "bcgs", repeat=1)
    assert out["ksp"] == "bcgs" and out["converged_reason"] > 0 and out["relative_residual"] < 1e-8
    assert all(math.isfinite(out[k]) for k in ("per_unknown_s", "solve_s", "first_solve_s"))

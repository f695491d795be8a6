"""benchmarks/spool_coupled_iteration.py reads the coupled run's own iteration log: the parser against lines in
the format the coupler and the Navier-Stokes participant write (participant.py, the IB projection's line)."""
import pytest

from fsi_cases import coupled_iteration_benchmark

bench = coupled_iteration_benchmark()

LOG = """\
[fluid] fluid step 1 t=0.01: CFL 0, pressure its 0 (res 0.00e+00), velocity its [0, 0, 0]
[fluid] fluid step 1: IB projection 30 Krylov iterations, wall 7.00 s (forcing 6.00 s, pressure solve 0.50 s, advection 0.20 s)
step      1 t=0.01 it   1  force |d|=0.000e+00 rel=0.000e+00 ok  displacement |d|=1.6e-04 rel=9.5e-04
[fluid] fluid step 1: IB projection 4 Krylov iterations, wall 1.00 s (forcing 0.60 s, pressure solve 0.30 s, advection 0.00 s)
step      1 t=0.01 it   2  force |d|=6.0e+01 rel=1.0e+00  displacement |d|=1.9e-08 rel=1.1e-07 ok
[fluid] fluid step 2: IB projection 20 Krylov iterations, wall 5.00 s (forcing 4.00 s, pressure solve 0.40 s, advection 0.25 s)
step      2 t=0.02 it   1  force |d|=1.4e-02 rel=2.4e-04  displacement |d|=2.0e-04 rel=1.2e-03
[fluid] fluid step 2: IB projection 2 Krylov iterations, wall 0.70 s (forcing 0.30 s, pressure solve 0.25 s, advection 0.00 s)
step      2 t=0.02 it   2  force |d|=8.1e+01 rel=1.3e+00  displacement |d|=9.0e-08 rel=5.3e-07 ok
[fluid] fluid step 2: IB projection 0 Krylov iterations, wall 0.15 s (forcing 0.01 s, pressure solve 0.00 s, advection 0.00 s)
step      2 t=0.02 it   3  force |d|=5.2e-02 rel=8.4e-04  displacement |d|=7.3e-10 rel=4.3e-09 ok
"""


def test_parser_pairs_each_fluid_line_with_its_coupling_iteration():
    rows = bench.parse(LOG)
    assert [(r["step"], r["iteration"], r["krylov"]) for r in rows] == [(1, 1, 30), (1, 2, 4), (2, 1, 20), (2, 2, 2),
                                                                         (2, 3, 0)]
    assert rows[2]["wall"] == 5.0 and rows[2]["forcing"] == 4.0 and rows[2]["pressure"] == 0.4


def test_summary_leaves_out_the_warmup_and_splits_the_iteration():
    progress = ("fsi progress: step 1/3  t = 0.01/0.03 s  it   2  res 1e-5  elapsed 0:00:08  ETA 0:00:16\n"
                "fsi progress: step 2/3  t = 0.02/0.03 s  it   3  res 1e-7  elapsed 0:00:14  ETA 0:00:07\n"
                "fsi progress: step 3/3  t = 0.03/0.03 s  it   3  res 1e-7  elapsed 0:00:20  ETA 0:00:00\n")
    res = bench.summarise(bench.parse(LOG), warmup=1, step_seconds=bench.step_seconds(progress, warmup=1))
    m = res["per_iteration_s"]
    assert res["steps"] == 1 and res["iterations_per_step"] == 3
    assert m["wall"] == pytest.approx((5.0 + 0.7 + 0.15) / 3)
    assert m["other"] == pytest.approx(m["wall"] - m["forcing"] - m["pressure"] - m["advection"])
    assert res["by_iteration"][1] == {"count": 1, "wall": 5.0, "krylov": 20.0}
    assert res["fluid_per_step_s"] == pytest.approx(5.85)
    assert res["step_s"] == 6.0 and res["projected_run_h"] == pytest.approx(6.0 * 2000 / 3600)

"""Pairing identified modes with vacuum modes (the frequency table)."""
import numpy as np

from postprocess.pairing import pair_modes, shares_from_amplitude
from postprocess.report import unique_vacuum

X, Y, Z = np.eye(3)


def test_common_factor_survives_a_missing_mode():
    # added mass lowers all five modes by 0.8; the 4 Hz mode is not seen at the probe. Rank pairing
    # would pair 5 x 0.8 = 4 Hz with the 4 Hz vacuum mode (ratio 1.0); the assignment skips it
    vacuum = [1.0, 2.0, 3.0, 4.0, 5.0]
    here = [0.8, 1.6, 2.4, 4.0]
    assert pair_modes(here, vacuum, max_ratio=1.05) == {0: 0, 1: 1, 2: 2, 3: 4}


def test_direction_of_motion_resolves_reordered_families():
    # the strip-theory spool run: in water the out-of-plane (z) mode at 3.419 Hz drops below the
    # in-plane (x) one at 3.104 Hz; ratios alone would pair them in order, the directions do not
    vacuum = [3.104, 3.419]
    here = [2.8243, 2.8686]
    pairs = pair_modes(here, vacuum, [Z, X], [X, Z], max_ratio=1.05)
    assert pairs == {0: 1, 1: 0}


def test_vacuum_run_pairs_with_factor_one():
    # time integration shifts high modes (Newmark at dt = 5 ms: 52.9 -> 44.2 Hz): too far to pair
    pairs = pair_modes([3.0876, 18.634, 44.164], [3.09, 19.185, 52.943], common_ratio=1.0)
    assert pairs == {0: 0, 1: 1}


def test_shares_and_repeated_eigenvalues():
    assert np.allclose(shares_from_amplitude({"a.y": 3.0, "b.y": 4.0, "a.z": 5.0}), [0, 0.5, 0.5])
    vac = unique_vacuum({"modes": [{"frequency_hz": 3.09, "dominant_direction": "y"},
                                   {"frequency_hz": 3.09, "dominant_direction": "z"},
                                   {"frequency_hz": 19.2, "translational_share": {"x": 0.0, "y": 1.0, "z": 0.0}}]})
    assert [(f, k) for f, k, _ in vac] == [(3.09, 2), (19.2, 1)]
    assert np.allclose(vac[0][2], [0, 0.5, 0.5]) and np.allclose(vac[1][2], Y)

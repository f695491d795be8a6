"""Fixtures of the immersed-boundary tests (beam builders are in ib_beams.py).

The folder goes on sys.path so that `from ib_beams import ...` works under pytest's importlib import mode
(which does not add test folders to sys.path) as well as the default prepend mode."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)

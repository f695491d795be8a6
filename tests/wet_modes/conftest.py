"""Wet-modes tests reuse the structure tests' exact Timoshenko roots and the immersed-boundary cases."""
import sys
from pathlib import Path

_TESTS = Path(__file__).resolve().parents[1]
for folder in (_TESTS / "structure", _TESTS / "fsi", _TESTS / "wet_modes"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

"""Fluid tests share small case builders (fluid_cases.py)."""
# the fluid tests share small case builders (fluid_cases.py); with --import-mode=importlib pytest does not
# put test folders on sys.path, so add this one
import sys as _sys
from pathlib import Path as _Path

if str(_Path(__file__).parent) not in _sys.path:
    _sys.path.insert(0, str(_Path(__file__).parent))

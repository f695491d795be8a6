"""The structure tests share helper modules (beams.py, timoshenko_reference.py) in this folder; with
pytest's importlib import mode the folder is not on sys.path by itself."""
import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

"""`python -m postprocess RESULTS_DIR [--compare DIR]`: the same as `fsi postprocess`, for use without
the CLI. Prints the frequency table; exit 2 when the folder has no usable history.h5."""
from __future__ import annotations

import argparse
import sys

from .pipeline import run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m postprocess", description=__doc__.split("\n")[0])
    parser.add_argument("results_dir")
    parser.add_argument("--compare", help="second results folder (e.g. the strip-theory run) for the table")
    parser.add_argument("--method", choices=("era", "lsce"), default="era", help="candidate stage")
    parser.add_argument("--band", type=float, default=None, help="highest frequency of interest [Hz]")
    args = parser.parse_args(argv)
    try:
        result = run(args.results_dir, compare=args.compare, method=args.method, band_hz=args.band)
    except (FileNotFoundError, ValueError) as exc:
        print(f"postprocess: {exc}", file=sys.stderr)
        return 2
    print(result["table"], end="")
    for name, path in result["files"].items():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

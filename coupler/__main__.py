"""`python -m coupler CASE`: the coupler process of an MPMD run (see coupler/runner.py)."""
import sys

from coupler.runner import main

sys.exit(main())

"""`python -m structure_solver CASE`: the structure participant of an MPMD run."""
import sys

from coupler.participant import main

sys.exit(main("structure"))

"""`python -m fluid_solver CASE`: the fluid participant of an MPMD run."""
import sys

from coupler.participant import main

sys.exit(main("fluid"))

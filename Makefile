# fsi-cosim: the two commands of a fresh machine are `make demo` and `make test`.
VENV   := .venv
PY     := $(VENV)/bin/python
FSI    := $(VENV)/bin/fsi
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1

.PHONY: bootstrap demo seed test test-fast bench clean

bootstrap:            ## Debian's numerical stack + .venv with the project (fast no-op when done)
	@bash tools/bootstrap.sh

demo: bootstrap       ## the spool pluck test: vacuum modes, strip-theory pluck run, frequency table
	@bash tools/demo.sh

seed: bootstrap       ## the seed experiment: Navier-Stokes pluck of the spool, run or resumed (HOURS), then the table
	@bash tools/seed.sh

test: bootstrap       ## the whole test suite (unit, MPI integration, verification)
	$(PY) -m pytest -q tests

test-fast: bootstrap  ## unit tests only (no MPMD runs)
	$(PY) -m pytest -q -m "not mpi" tests

bench: bootstrap      ## benchmarks: print figures and ratios
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf results .pytest_cache

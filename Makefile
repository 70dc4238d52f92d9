# nomo: one-command setup on a fresh Debian 12 (bookworm) or 13 (trixie).
#   make demo   the solar-array deployment scene on a coarse mesh, end to end (installs first)
#   make test   the default test suite (installs first)
# Both are idempotent: a second run installs nothing.

SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
# Debian packages, used as the system ships them (never pip-installed).
DEB_PACKAGES := python3-dolfinx python3-petsc4py python3-slepc4py python3-mpi4py \
	python3-gmsh gmsh python3-h5py python3-scipy python3-matplotlib python3-pytest \
	python3-pytest-xdist python3-venv python3-setuptools libopenblas0-pthread mpi-default-bin
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
DEMO_OUT ?= demo-output
PYTEST_ARGS ?=
# The default and slow suites run their test files on one pytest worker per core (pytest-xdist;
# a file's tests stay on one worker, so module fixtures are built once). TEST_JOBS=1 runs serially.
TEST_JOBS ?= $(shell nproc 2>/dev/null || echo 1)
XDIST := $(if $(filter-out 0 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadfile,)
# One BLAS thread per worker when the workers fill the cores (unless the caller sets it): two workers with
# two OpenBLAS threads each oversubscribe the 2 cores (make test-portability tests 1 and 2 threads on purpose).
BLAS1 := $(if $(XDIST),OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=$${OMP_NUM_THREADS:-1},)

.PHONY: all setup deb venv demo test test-hard test-mpi test-slow test-portability lint bench clean

all: test

setup: deb venv

# Install only the packages that are missing (dpkg-query says which).
deb:
	@missing=$$(for p in $(DEB_PACKAGES); do \
	    dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	    echo "nomo setup: installing Debian packages:" $$missing; \
	    $(SUDO) apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $$missing; \
	fi

# A virtual environment on /usr/bin/python3 that sees Debian's packages,
# with nomo installed in editable mode (re-installed when pyproject.toml changes).
venv: $(VENV)/.nomo-installed $(VENV)/.exudyn-tried $(VENV)/.dev-installed

$(VENV)/.nomo-installed: pyproject.toml | deb
	@[ -x $(PY) ] || { echo "nomo setup: creating $(VENV)"; /usr/bin/python3 -m venv --system-site-packages $(VENV); }
	@echo "nomo setup: installing nomo (editable) into $(VENV)"
	@$(PY) -m pip install -q --no-build-isolation --no-deps --no-index -e .
	@touch $@

# Exudyn: the optional `bench` extra (benchmarks, and the Exudyn export test, which skips without it).
# Tried once per venv; without PyPI the failure is reported, not fatal.
$(VENV)/.exudyn-tried: | $(VENV)/.nomo-installed
	@$(PY) -c "import exudyn" 2>/dev/null || $(PY) -m pip install -q --disable-pip-version-check \
	    --timeout 20 --retries 1 exudyn || echo "nomo setup: exudyn not installed (optional: its tests skip)"
	@touch $@

# The development tools (pyproject's `dev` extra: ruff, pinned), from PyPI.
DEV_REQS := $(shell sed -n 's/^dev = \[\(.*\)\]/\1/p' pyproject.toml | tr -d '",')
$(VENV)/.dev-installed: pyproject.toml | $(VENV)/.nomo-installed
	@$(PY) -m pip install -q --disable-pip-version-check --timeout 20 --retries 1 $(DEV_REQS) \
	    || echo "nomo setup: $(DEV_REQS) not installed (PyPI unreachable?): make lint needs it"
	@touch $@

demo: setup
	$(VENV)/bin/nomo demo -o $(DEMO_OUT)

# The default suite (pyproject: -m 'not slow'); its last line is a one-line summary (tests/conftest.py).
test: setup
	$(BLAS1) $(PY) -m pytest $(XDIST) $(PYTEST_ARGS)

# The long runs the default suite leaves out (each builds its own inputs); CI runs them on the host release.
test-slow: setup
	$(BLAS1) $(PY) -m pytest -m slow $(XDIST) $(PYTEST_ARGS)

# The hard cases (tests/hard: faults, input limits, awkward numerics; README "What the hard cases guarantee"):
# all of them, the slow ones included (the fast ones also run in `make test`).
test-hard: setup
	$(BLAS1) $(PY) -m pytest -m 'slow or not slow' $(XDIST) tests/hard $(PYTEST_ARGS)

# The MPI-relevant tests: tests/parallel in one `mpirun -n 2` (every rank runs every test on COMM_WORLD:
# collectives, distributed solves, rank-0 errors), then the tests that compare 2 ranks with 1 (marker
# `mpi`; each starts its own `mpirun -n 2`). OpenMPI's root and oversubscription switches: 2 ranks on
# any core count, also as root (CI).
MPI_ENV := OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 \
	PRTE_MCA_rmaps_default_mapping_policy=:oversubscribe OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
test-mpi: setup
	$(MPI_ENV) timeout 900 mpirun -n 2 $(PY) -m tests.parallel $(PYTEST_ARGS)
	$(BLAS1) $(PY) -m pytest -m mpi $(XDIST) $(PYTEST_ARGS)

# The round-off-level tests under several OpenBLAS kernels and 1 and 2 BLAS threads (docs/ci.md).
test-portability: setup
	bash .ci/portability.sh $(PY)

# ruff over the whole tree (configuration: pyproject.toml [tool.ruff]).
lint: setup
	@$(PY) -m ruff --version >/dev/null 2>&1 || { echo "make lint: ruff is not installed in $(VENV) (pip install $(DEV_REQS))"; exit 2; }
	$(PY) -m ruff check .

bench: setup
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

# Every target creates .venv at the repository root when missing and installs the project into it,
# from the lock: requirements.lock pins every distribution (with hashes) that demo, test and .ci/run
# install, the build tools (pip, setuptools, wheel) and the locker (uv) included. A changed lock
# makes a new .venv, so `pip freeze --all` in .venv is the lock, distribution for distribution
# (tests/test_lock.py checks it). `make lock` regenerates it from pyproject.toml: upgrading is a
# deliberate commit that runs the suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements.lock
LOCKED := $(VENV)/.locked
STAMP := $(VENV)/.installed
# the build tools next to every extra of pyproject.toml (the extras by use and the test tools)
LOCK_TOOLS := pip 'setuptools>=84.2' 'wheel>=0.48' uv

.PHONY: demo test test-realtime test-wine lint typecheck bench fmu lock clean

$(LOCKED): $(LOCK)
	rm -rf $(VENV)
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check --require-hashes --no-deps -r $(LOCK)
	touch $(LOCKED)

# the project itself on top of the lock: no dependency resolution, no build isolation (the build
# tools are the lock's)
$(STAMP): $(LOCKED) pyproject.toml setup.py bearing_model/_fastcore.c $(wildcard bearing_model/kernel/*.[ch])
	@# setuptools reports every editable install with a multi-line BuildBackendWarning ("Editable
	@# installation."): informational, not a problem of this project's packaging; filtered here
	PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install -q \
		--disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $(STAMP)

lock: $(LOCKED)
	printf '%s\n' $(LOCK_TOOLS) | $(BIN)/uv pip compile pyproject.toml - --all-extras \
		--python-version 3.11 --generate-hashes --custom-compile-command 'make lock' -q -o $(LOCK)

demo: $(STAMP)
	$(BIN)/python examples/demo.py

# two tiers: `make test` runs everything but the real-time acceptance tests (cross-process stream,
# stalls, hybrid in real time, live view and browser), `make test-realtime` runs those; .ci/run runs
# both. Each prints its 10 slowest tests. `make test` spreads the suite over the machine's cores
# (pytest-xdist; TEST_JOBS=1 runs it in one process); the real-time tier runs in one process.
TEST_JOBS ?= auto
test: lint
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) -m "not realtime" --durations=10

test-realtime: $(STAMP)
	$(BIN)/python -m pytest -q -m realtime --durations=10

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy bearing_model rig_bridge fmu_src build.py

typecheck: lint

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

fmu: $(STAMP)
	$(BIN)/python build.py

# opt-in Windows check: the win64 build of the C host and FMU under wine (apt-get install wine64;
# the first start creates the wine prefix, ~10 s); also writes docs/fmu-compatibility.md
test-wine: $(STAMP)
	VFS_TEST_WINE=1 VFS_FMU_COMPAT_WRITE=1 $(BIN)/python -m pytest -q tests/fmu/test_native_fmu.py tests/fmu/test_native_hosts.py

clean:
	rm -rf dist build out *.egg-info

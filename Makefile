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
# the build tools next to every extra of pyproject.toml (the extras by use and the test tools);
# build, auditwheel and patchelf (auditwheel repair needs it) make the wheel (make wheel)
LOCK_TOOLS := pip 'setuptools>=84.2' 'wheel>=0.48' uv 'build>=1.6' 'auditwheel>=6.8' \
	'patchelf>=0.19'

.PHONY: demo test test-realtime test-wine test-wheel test-installed lint typecheck bench fmu wheel lock clean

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
# both, then `make test-installed` (below). Each prints its 10 slowest tests. `make test` spreads the suite over the machine's cores
# (pytest-xdist; TEST_JOBS=1 runs it in one process; --dist loadgroup keeps the blocks of one doc
# page on one worker, in page order); the real-time tier runs in one process.
TEST_JOBS ?= auto
test: lint
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) --dist loadgroup -m "not realtime" --durations=10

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

# the sdist and the wheel in dist/ (docs/install.md): the prebuilt native FMU templates (FMI 2 and
# 3, for WHEEL_PLATFORMS: win64 and darwin (x86_64, and aarch64 in FMI 3) are cross-compiled by zig
# from the lock, win64 also by mingw; darwin is built, never run here) are built into
# fmu_src/templates/ (package data, git-ignored), then `python -m build` (pyproject-build) with the lock's build
# tools (no isolation; it builds the sdist, then the wheel from the sdist), then auditwheel
# repairs the linux wheel to a manylinux tag (the kernel needs only libc and libm)
WHEEL_PLATFORMS ?= linux64,win64,darwin
wheel: $(STAMP)
	rm -rf fmu_src/templates build/wheel-templates dist/vfs_twin-* vfs_twin.egg-info
	$(BIN)/python build.py --only native --dest build/wheel-templates --platforms $(WHEEL_PLATFORMS)
	mkdir -p fmu_src/templates
	cp -r build/wheel-templates/native/fmi2 build/wheel-templates/native/fmi3 fmu_src/templates/
	@# pyproject-build is `python -m build`, which the checkout's build.py would shadow
	$(BIN)/pyproject-build --no-isolation --outdir dist .
	@# the sdist's egg-info would shadow the editable install's metadata (entry points) of .venv
	rm -rf vfs_twin.egg-info
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/auditwheel repair --wheel-dir dist \
		dist/vfs_twin-*-linux_x86_64.whl
	rm dist/vfs_twin-*-linux_x86_64.whl
	$(BIN)/auditwheel show dist/vfs_twin-*-manylinux*.whl
	ls -l dist/vfs_twin-*

# the wheel's acceptance (tests/test_wheel.py): make wheel, then the tests that install it into a
# fresh venv outside the checkout (also run by make test, which builds a wheel of its own)
test-wheel: wheel
	VFS_WHEEL_DIST=dist $(BIN)/python -m pytest -q tests/test_wheel.py --durations=5

# the test suite against the installed wheel (issue 32; .ci/run's third tier): make wheel's wheel
# installed without dependencies into build/installed-venv, a venv of its own made from the lock;
# its pytest (not python -m pytest, which would put the checkout on sys.path) runs TESTS from the
# checkout (default: the whole suite but the real-time tier, as make test), and tests/conftest.py
# refuses to run when bearing_model is the checkout's (VFS_TEST_INSTALLED; the few tests of the
# checkout itself skip themselves then: the pages' commands, two of tests/fmu)
INSTALLED := build/installed-venv
TESTS ?= tests
test-installed: wheel
	rm -rf $(INSTALLED)
	$(PY) -m venv $(INSTALLED)
	$(INSTALLED)/bin/python -m pip install -q --disable-pip-version-check --require-hashes \
		--no-deps -r $(LOCK)
	$(INSTALLED)/bin/python -m pip install -q --disable-pip-version-check --no-deps \
		dist/vfs_twin-*-manylinux*.whl
	cd / && VFS_TEST_INSTALLED=1 $(CURDIR)/$(INSTALLED)/bin/vfs --version
	@# VFS_WHEEL_DIST: tests/test_wheel.py checks this same wheel instead of building one
	VFS_TEST_INSTALLED=1 VFS_WHEEL_DIST=dist $(INSTALLED)/bin/pytest -q -p no:cacheprovider \
		-n $(TEST_JOBS) --dist loadgroup -m "not realtime" --durations=10 $(TESTS)

# opt-in Windows check: the win64 build of the C host and FMU under wine (apt-get install wine64;
# the first start creates the wine prefix, ~10 s); also writes docs/fmu-compatibility.md
test-wine: $(STAMP)
	VFS_TEST_WINE=1 VFS_FMU_COMPAT_WRITE=1 $(BIN)/python -m pytest -q tests/fmu/test_native_fmu.py tests/fmu/test_native_hosts.py

clean:
	rm -rf dist build out *.egg-info fmu_src/templates

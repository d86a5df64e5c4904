# Set-up and main jobs. `make run` and `make test` work on a fresh machine with Python 3.11.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
BUILT := $(VENV)/.built
# The package is rebuilt (mypyc compiles the hot modules: the closed loop and the planners'
# driving law, metro_ato/_compiled.py)
# whenever one of these changes; a stale build would otherwise fall back to pure Python.
CORE_SOURCES := $(wildcard metro_ato/control/*.py metro_ato/plant/*.py) metro_ato/model/tables.py \
	metro_ato/planning/driving_law.py metro_ato/_compiled.py

.PHONY: setup run test test-core clean

setup: $(BUILT)

$(STAMP): requirements.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)" >&2; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip==26.3"
	$(PY) -m pip install --quiet -r requirements.txt
	touch $(STAMP)

$(BUILT): $(STAMP) setup.py setup.cfg $(CORE_SOURCES)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -c "import metro_ato; print('metro_ato core:', metro_ato.BUILD)"
	touch $(BUILT)

run: setup
	$(PY) scripts/run_ato.py --out out/run --overwrite

# Two workers (pytest-xdist; one per core here), each test file on one worker (with the files
# it shares a costly session fixture with), the longest first (tests/conftest.py); then the
# tests that measure wall-clock behaviour alone (the `serial` marker, tests/conftest.py).
# Where the time goes (CPU per test): tests/timing.py.
# The serial part collects only the files that hold serial tests (tests/conftest.py).
# Byte code is cached (__pycache__, git-ignored) even where PYTHONDONTWRITEBYTECODE is set:
# otherwise every test process, and every process a test starts, compiles the tests (pytest's
# rewritten asserts) and the package from source again.
TEST_WORKERS ?= 2
PYTEST := PYTHONDONTWRITEBYTECODE= $(PY) -m pytest -q
test: setup
	$(PYTEST) -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder -m "not serial" tests
	$(PYTEST) -m serial tests

# Everything that starts no DDS participant: the quick loop while working on the core.
test-core: setup
	METRO_ATO_TEST_CORE=1 $(PYTEST) -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder -m "not dds and not serial" tests
	METRO_ATO_TEST_CORE=1 $(PYTEST) -m "not dds and serial" tests

clean:
	rm -rf $(VENV) out .pytest_cache build metro_ato_core__mypyc.*.so
	find metro_ato -name '*.so' -delete
	find metro_ato tests scripts -name __pycache__ -type d -prune -exec rm -rf {} +
	rm -f metro_ato/_compiled_manifest.json

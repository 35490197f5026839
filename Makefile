# rigidbench: `make test` and `make reproduce` set everything up themselves on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup lock test lint check certify reproduce bench bench-compare clean

# The compiled kernels are built once per machine and version (about a minute) and cached; later runs load them.
setup: $(STAMP)
	$(BIN)/python -m rigidbench.estimators.compiled

# Every dependency comes from requirements.lock at its exact version and hash (the environment the committed
# results were made in); the project itself is installed on top, without resolving anything again.
$(STAMP): pyproject.toml setup.py requirements.lock scripts/system-libs.sh
	bash scripts/system-libs.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Re-resolve requirements.lock to the newest versions pyproject.toml allows; then `make reproduce` and commit both.
lock:
	bash scripts/lock.sh

lint: setup
	$(BIN)/ruff check estimators experiments tests examples scripts
	$(BIN)/ruff format --check estimators experiments tests examples scripts

test: setup lint
	$(BIN)/python -m pytest
	bash scripts/test-example-plugin.sh

check: setup
	$(BIN)/rigidbench check

# After changing a built-in's module or its kernel: the agreement tests, then the record of the sources they passed
# with (estimators/compiled/agreement.json); until then that method runs on its numpy path (docs/design.md, Sec. 13).
certify: setup
	$(BIN)/python -m pytest tests/test_compiled.py -q
	$(BIN)/python -c "from rigidbench.estimators import agreement; print('recorded', agreement.record())"

reproduce: setup
	$(BIN)/rigidbench reproduce --out results --paper paper

# Speed, with pytest-benchmark: every estimator beside its peers in one run (not part of `make test`).
BENCH = $(BIN)/python -m pytest tests/benchmarks --benchmark-only -q

bench: setup
	mkdir -p .benchmarks
	$(BENCH) --benchmark-json=.benchmarks/latest.json
	$(BIN)/rigidbench bench-report .benchmarks/latest.json --out results/benchmarks.md --summary results/benchmarks.json

# Compare a fresh run with the committed one; exits 1 on a regression beyond the noise band.
bench-compare: setup
	mkdir -p .benchmarks
	$(BENCH) --benchmark-json=.benchmarks/current.json
	$(BIN)/rigidbench bench-compare results/benchmarks.json .benchmarks/current.json

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks

# rigidbench: `make test` and `make reproduce` set everything up themselves on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test lint check reproduce bench bench-compare clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/system-libs.sh
	bash scripts/system-libs.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,dev]'
	touch $(STAMP)

lint: setup
	$(BIN)/ruff check estimators experiments tests examples
	$(BIN)/ruff format --check estimators experiments tests examples

test: setup lint
	$(BIN)/python -m pytest

check: setup
	$(BIN)/rigidbench check

reproduce: setup
	$(BIN)/rigidbench reproduce

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks

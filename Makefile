# rlspaace: `make run` sets up and runs Case 1 (train, evaluate, compare); `make test` the tests.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# numba cache: ~/.cache/rlspaace/numba/<hash of the sources>, the plain CLI's default too
# (rlspaace/runtime.py); set RLSPAACE_NUMBA_CACHE to move it
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench reproduce clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/rlspaace train scenarios/case1.yaml
	$(BIN)/rlspaace evaluate
	$(BIN)/rlspaace compare spaace baseline

# lint first: ruff is clean on the whole tree and stays so
test: lint
	$(BIN)/python -m pytest

# ruff: lint rules and format check (pyproject [tool.ruff])
lint: $(STAMP)
	$(BIN)/ruff check rlspaace tests bench
	$(BIN)/ruff format --check rlspaace tests bench

# DPsim (the side-by-side reference) goes into this venv only through the `bench` extra
bench: $(STAMP)
	$(BIN)/pip install -q -e '.[bench]'
	$(BIN)/rlspaace bench --json

clean:
	rm -rf $(VENV) .numba_cache results/*/   # the kernel cache stays in ~/.cache/rlspaace/numba

reproduce: $(STAMP)
	$(BIN)/rlspaace reproduce

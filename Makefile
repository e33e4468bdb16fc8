# Every target bootstraps .venv from pyproject.toml on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PYTEST_WORKERS ?= 2

.PHONY: demo test test-all lint bench-pddl bench-planner clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch is pinned to the CPU wheel that lies on local disk (a bare `torch` pulls a CUDA build)
	$(BIN)/python -m pip install -q "torch==2.13.0"
	# compat mode: a plain path entry instead of an import-hook finder (cheaper start-up)
	$(BIN)/python -m pip install -q -e ".[learn,test]" --config-settings editable_mode=compat
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python examples/demo.py

test: $(STAMP)
	$(BIN)/ruff check unipred_pddl envs2d tests examples
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) tests

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) -m "" tests

lint: $(STAMP)
	$(BIN)/ruff check unipred_pddl envs2d tests examples

bench-pddl: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_pddl

bench-planner: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_planner

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache

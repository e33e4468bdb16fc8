# Every target bootstraps .venv from pyproject.toml on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PYTEST_WORKERS ?= 2
# what mypy checks (configuration: [tool.mypy] in pyproject.toml)
TYPED := unipred_pddl envs2d domains_pddl examples

.PHONY: demo demo-pddl test test-all lint typecheck bench-pddl bench-planner bench-deadlines bench-startup bench-learn bench-proposers bench-paper clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch is pinned to the CPU wheel that lies on local disk (a bare `torch` pulls a CUDA build)
	$(BIN)/python -m pip install -q "torch==2.13.0"
	# compat mode: a plain path entry instead of an import-hook finder (cheaper start-up)
	$(BIN)/python -m pip install -q -e ".[learn,pddl,test]" --config-settings editable_mode=compat
	touch $(STAMP)

# The main job on the embedded default: Table Clean from fresh demonstrations to a learned,
# evaluated and exported PDDL domain (a few minutes on 2 cores; no network, key or GPU).
demo: $(STAMP)
	$(BIN)/python examples/demo.py
	$(BIN)/python examples/learn_table_clean.py --out runs/demo_table_clean

# Only the PDDL toolchain: the oracle Table Clean domain planned by the built-in planner and
# Fast Downward, plans checked by our validator and VAL.
demo-pddl: $(STAMP)
	$(BIN)/python examples/demo.py

test: $(STAMP)
	$(BIN)/ruff check unipred_pddl envs2d tests examples
	$(BIN)/mypy $(TYPED)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) tests

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) -m "" tests

lint: $(STAMP)
	$(BIN)/ruff check unipred_pddl envs2d tests examples

typecheck: $(STAMP)
	$(BIN)/mypy $(TYPED)

# The PDDL benchmarks read benchmarks/pddl (UNIPRED_BENCHMARKS=DIR reads a copy elsewhere).
bench-pddl: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_pddl

bench-planner: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_planner

# unipred plan --timeout 5 with every planner on ten hard tasks: wall time max and median.
bench-deadlines: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_deadlines

# unipred plan against Fast Downward's driver on a 4-block task: start-up, median of 10 runs each.
bench-startup: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_startup

bench-learn: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_learn

bench-proposers: $(STAMP)
	$(BIN)/python -m unipred_pddl.eval.bench_proposers

# The paper's grid (examples/experiments/paper.toml: 5 domains x seeds 0-4 x every method) into
# runs/paper; resumable (a rerun computes only the unfinished cells). Many hours on 2 CPUs.
bench-paper: $(STAMP)
	@$(BIN)/python -c "import ray" 2>/dev/null || echo "ray is not installed: the cells run one after another (for Ray: $(BIN)/python -m pip install -e '.[dist]')"
	$(BIN)/unipred experiment --config examples/experiments/paper.toml --out runs/paper

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache

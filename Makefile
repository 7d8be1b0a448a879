# qualify: `make qualify` sets everything up and runs the shipped campaigns; `make test` verifies.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
LOG    := $(VENV)/install.log

.PHONY: qualify test bench bench-scale lint format clean browser junit-schema mutate

# pip's output goes to $(LOG), shown only when the set-up fails.
$(STAMP): pyproject.toml
	@echo "setting up $(VENV) (pip's log: $(LOG))"
	@$(PYTHON) -m venv $(VENV)
	@{ $(PY) -m pip install --quiet --upgrade pip && \
	   $(PY) -m pip install --quiet -e '.[dev]'; } >$(LOG) 2>&1 || \
	  { cat $(LOG); echo "set-up failed: the pip log above is in $(LOG)"; exit 1; }
	@touch $(STAMP)

qualify: $(STAMP)
	$(VENV)/bin/qualify run campaigns/*.yaml --out reports --exit-zero

test: $(STAMP) browser junit-schema
	$(PY) -m pytest

# The report tests' browser: the system's, Playwright's cache, else installed (one line says which).
browser: $(STAMP)
	@$(PY) scripts/find_browser.py

# The Jenkins JUnit schema the junit.xml tests validate against (from PyPI; not in this repository).
junit-schema: $(STAMP)
	@$(PY) scripts/junit_schema.py

# Mutation testing of the verdict layer (docs/verification.md); not part of make test. mutmut
# keeps its work in mutants/ and re-tests only what changed; rm -rf mutants for a fresh run.
mutate: $(STAMP) junit-schema
	$(VENV)/bin/mutmut run --max-children 2
	$(PY) scripts/mutation_score.py

bench: $(STAMP)
	$(PY) -m benchmarks.run

# the shipped Monte Carlo campaign at 100 and 1000 runs (10,000 with QUALIFY_BENCH_10000=1)
bench-scale: $(STAMP)
	$(PY) -m benchmarks.monte_carlo_scale

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

clean:
	rm -rf $(VENV) reports bench test-artifacts .pytest_cache .ruff_cache build mutants
	find . -name __pycache__ -prune -exec rm -rf {} +

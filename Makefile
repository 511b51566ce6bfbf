# cpod: every target works on a fresh clone (it makes the venv first).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CPOD := $(BIN)/cpod

.PHONY: install test lint reproduce reproduce-quick bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@# Compile the kernels' machine code once (numba caches it; about a minute): each
	@# model's stride, the scipy path's functions, a sweep's and a sweep of runs' loops.
	$(CPOD) stride --height 0.36 --speed 0.7 --angle 35 --plot $(VENV)/warm-up.png > /dev/null
	$(CPOD) stride --height 0.36 --speed 0.7 --angle 35 --integrator scipy > /dev/null
	$(CPOD) stride --model slip --height 0.42 --speed 0.7 --angle 15 > /dev/null
	$(CPOD) sweep configs/quick.yaml --out $(VENV)/warm-up --force --quiet > /dev/null
	$(CPOD) sweep configs/survival-cpod-raibert.yaml --out $(VENV)/warm-up-runs --force --quiet > /dev/null
	touch $(STAMP)

test: $(STAMP)
	@# (two processes or more: the suite takes over 3 minutes on one core)
	$(BIN)/python -m pytest -q -n auto

lint: $(STAMP)
	$(BIN)/ruff check cpod tests benchmarks
	$(BIN)/ruff format --check cpod tests benchmarks
	$(BIN)/lint-imports

# The paper's Table 2 and Fig. 3 (and a Fig. 2), with and without toe -> rolling
# re-entry, under both readings of the touchdown angle (the leg's, the virtual
# leg's), into results/table2*/.
TABLE2 := table2 table2-toe-to-rolling table2-virtual-leg table2-virtual-leg-toe-to-rolling

reproduce: $(STAMP)
	for c in $(TABLE2); do $(CPOD) sweep configs/$$c.yaml --force --quiet || exit 1; done
	$(CPOD) report $(addprefix results/,$(TABLE2))
	@# docs/gaits.md: a gait family of the full C-Pod and its survival map under control
	$(CPOD) gaits configs/gaits-cpod-damped.yaml > /dev/null
	$(CPOD) sweep configs/survival-cpod-raibert.yaml --force --quiet
	$(CPOD) report results/survival-cpod-raibert > /dev/null
	$(CPOD) sweep configs/survival-cpod-placed.yaml --force --quiet
	$(CPOD) report results/survival-cpod-placed > /dev/null
	$(CPOD) sweep configs/survival-cpod-toe-placed.yaml --force --quiet
	$(CPOD) report results/survival-cpod-toe-placed > /dev/null

reproduce-quick: $(STAMP)
	$(CPOD) sweep configs/quick.yaml --force --quiet
	$(CPOD) report results/quick

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_stride.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/table2_convergence.py
	$(BIN)/python benchmarks/bench_run.py
	$(BIN)/python benchmarks/bench_baseline.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache .import_linter_cache results/quick
	rm -rf results/*/strides.* results/*/manifest.json results/*/chunks
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# The two commands of the README's quick start, and a few helpers.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUN_DIR ?= runs/dam_break
# the dam break of the paper's section 5.1 at half its resolution (30 x 60 fluid particles): about 15 s
RUN_SET ?= --set resolution.dx=0.016666666666666666

.PHONY: run test venv clean validate bench accuracy studies wave-studies

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/isph run dam_break --out $(RUN_DIR) $(RUN_SET) --overwrite
	$(BIN)/isph plot $(RUN_DIR)
	@echo "results: $(RUN_DIR)/probes.csv, $(RUN_DIR)/summary.json, $(RUN_DIR)/snapshots.pvd (ParaView); plots: $(RUN_DIR)/plots"

# long validation runs (docs/validation.md): still tank and the dam break at the paper's resolution
validate: $(STAMP)
	@status=0; \
	$(BIN)/isph validate still_tank --out runs/validate/still_tank --overwrite || status=1; \
	$(BIN)/isph validate dam_break --out runs/validate/dam_break --overwrite || status=1; \
	exit $$status

# the paper's section-5.1 pressure studies (docs/validation.md), in parallel on all cores
studies: $(STAMP)
	@status=0; \
	$(BIN)/isph study impact_pressure --out runs/studies/impact_pressure || status=1; \
	$(BIN)/isph study height_series --out runs/studies/height_series || status=1; \
	exit $$status

# the paper's section-5.2/5.3 solitary-wave studies (docs/validation.md), in parallel on all cores
wave-studies: $(STAMP)
	@status=0; \
	$(BIN)/isph study solitary_wave --out runs/studies/solitary_wave || status=1; \
	$(BIN)/isph study solitary_impact --out runs/studies/solitary_impact || status=1; \
	exit $$status

# the solver benchmark (steps from 1e4 to 1e6 particles) and whole runs (the paper's dam break to 1.7 s, its
# first 0.5 s at 30k particles): several minutes (docs/performance.md)
bench: $(STAMP)
	$(BIN)/isph bench solver run --out runs/bench

accuracy: $(STAMP)
	$(BIN)/isph accuracy --out runs/accuracy

# the test suite in one process per core (pytest-xdist); TEST_WORKERS=0 runs it in this process alone
TEST_WORKERS ?= auto
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)

clean:
	rm -rf runs .pytest_cache

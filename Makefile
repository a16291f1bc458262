# make run   -- create the virtual environment, install, run the main job (a cooperative
#               scenario, headless, with a summary)
# make test  -- create the environment if needed and run the whole test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
RUN_ARGS ?= ihp --seed 1 --report out/report.json

.PHONY: run test bench venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/carma sim run $(RUN_ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest -n auto --maxprocesses 4

bench: $(STAMP)
	$(BIN)/python bench/bench_runtime.py

clean:
	rm -rf $(VENV) out build src/*.egg-info .pytest_cache

# hosejax: the two commands a newcomer types are `make run` and `make test`.
# Both create .venv with `python3 -m venv` when it is missing and install the package with its test extra.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hosejax-installed

.PHONY: run test lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test]'
	touch $(STAMP)

## The main job: the thesis's headline results for the parameters (3.49).
run: $(STAMP)
	$(BIN)/hosejax point
	$(BIN)/hosejax scan --axis u0 --from 0.01 --to 2
	$(BIN)/hosejax scan --axis xi --from 0.01 --to 150 --u0 1

## The test suite (float64 everywhere; a few minutes on 2 cores).
test: $(STAMP)
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check hosejax tests benchmarks
	$(BIN)/ruff format --check hosejax tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

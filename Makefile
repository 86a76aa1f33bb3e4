# hosejax: the two commands a newcomer types are `make run` and `make test`.
# Both create .venv with `python3 -m venv` when it is missing and install the package with its test extra.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hosejax-installed
BENCH_STAMP := $(VENV)/.hosejax-bench-installed

CONFIGS := $(sort $(wildcard configs/fig1_*.yaml)) $(sort $(wildcard configs/fig3_*.yaml)) configs/surface4d.yaml \
           configs/mpoint_refinement.yaml configs/flutter_map.yaml \
           configs/flutter_limit_cycle.yaml

.PHONY: run test bench lint docs tutorials clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test]'
	touch $(STAMP)

## The main job: every figure config -> sweeps/<name>.h5 -> sweeps/<name>*.png (a few minutes on 2 cores).
## The steps run in one process (`hosejax batch`: JAX starts once, shared programs compile once).
## One header line per step on stderr ([3/50] sweep configs/fig1_3.yaml), the command's own report on
## stdout, progress on stderr (a bar on a terminal that vanishes when the step ends, in a log a line
## every 30 s of a longer step: HOSEJAX_PROGRESS_INTERVAL=SECONDS to change it), and at the end each
## step's time and compile time.
## A step is a hosejax command and its arguments, with | for the spaces (make splits the list on spaces).
SYNTHETIC := sweeps/synthetic
FLAPPING  := sweeps/flapping
STEPS := $(foreach config,$(CONFIGS),sweep|$(config)|--force plot|sweeps/$(basename $(notdir $(config))).h5) \
  fit|configs/fit_fold_at_half.yaml|--force plot|sweeps/fold_at_half.yaml \
  fit|configs/fit_equilibria.yaml|--force plot|sweeps/fit_equilibria.yaml \
  synth|--out|$(SYNTHETIC)/frames|--noise|2|--tilt|0.5|--force \
  track|--left|$(SYNTHETIC)/frames/left|--right|$(SYNTHETIC)/frames/right|--rest-left|$(SYNTHETIC)/frames/rest_left.png|--rest-right|$(SYNTHETIC)/frames/rest_right.png|--dt|1|--out|$(SYNTHETIC)/snapshots.h5|--force \
  koopman|$(SYNTHETIC)/snapshots.h5|--out|$(SYNTHETIC)/koopman.h5|--force plot|$(SYNTHETIC)/koopman.h5 \
  synth|--pipe|--u|5.4|--out|$(FLAPPING)/frames|--noise|2|--force \
  track|--left|$(FLAPPING)/frames/left|--right|$(FLAPPING)/frames/right|--rest-left|$(FLAPPING)/frames/rest_left.png|--rest-right|$(FLAPPING)/frames/rest_right.png|--dt|0.025|--time-unit|1|--out|$(FLAPPING)/snapshots.h5|--force \
  koopman|$(FLAPPING)/snapshots.h5|--out|$(FLAPPING)/koopman.h5|--force plot|$(FLAPPING)/koopman.h5

# the figures; the inverse problems (a fold put at u0 = 0.5, parameters fitted to measured
# equilibria); §5: a synthetic stereo experiment with known motion, tracked and analysed, and the
# flapping pipe past its flutter boundary, filmed, tracked and analysed (the README's walk-throughs)
run: $(STAMP)
	@printf '%s\n' $(foreach step,$(STEPS),'$(step)') | tr '|' ' ' | $(BIN)/hosejax batch -
	@echo "done: results (.h5) and the figures listed above (.png) are in sweeps/; the camera frames of the"
	@echo "§5 experiments are in sweeps/synthetic/frames/ and sweeps/flapping/frames/"

## The test suite (float64 everywhere), one worker per core (pytest-xdist; a test file stays on one
## worker, so the programs its tests share compile once).
test: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist loadfile

$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install -e '.[test,bench]'
	touch $(BENCH_STAMP)

## Benchmarks: hosejax side by side with the tools a user would pick instead (numpy, scipy, PyDMD,
## a numba-compiled peer); JSON records and summary.md in benchmarks/results/.
bench: $(BENCH_STAMP)
	$(BIN)/python benchmarks/run.py

## The documentation site (MkDocs, offline): docs/ -> site/; open site/index.html.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

## Every tutorial's ```sh blocks, run as written after the main job (docs/tutorials/*.md).
tutorials: run
	HOSEJAX_TUTORIALS=1 $(BIN)/python -m pytest tests/test_tutorials.py

lint: $(STAMP)
	$(BIN)/ruff check hosejax tests benchmarks
	$(BIN)/ruff format --check hosejax tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache site

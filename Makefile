# hosejax: the two commands a newcomer types are `make run` and `make test`.
# Both create .venv with `python3 -m venv` when it is missing and install the package with its test extra.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hosejax-installed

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
run: $(STAMP)
	@for config in $(CONFIGS); do \
	  name=$$(basename $$config .yaml); \
	  $(BIN)/hosejax sweep $$config --force --quiet || exit $$?; \
	  $(BIN)/hosejax plot sweeps/$$name.h5 || exit $$?; \
	done
	@# inverse problems: a fold put at u0 = 0.5, and parameters fitted to measured equilibria
	$(BIN)/hosejax fit configs/fit_fold_at_half.yaml --force --quiet
	$(BIN)/hosejax plot sweeps/fold_at_half.yaml
	$(BIN)/hosejax fit configs/fit_equilibria.yaml --force --quiet
	$(BIN)/hosejax plot sweeps/fit_equilibria.yaml
	@# §5: a synthetic stereo experiment with known motion, tracked and analysed (the README's round trip)
	$(BIN)/hosejax synth --out sweeps/synthetic --noise 2 --tilt 0.5 --force
	$(BIN)/hosejax track --left sweeps/synthetic/left --right sweeps/synthetic/right \
	  --rest-left sweeps/synthetic/rest_left.png --rest-right sweeps/synthetic/rest_right.png \
	  --dt 1 --out sweeps/synthetic/snapshots.h5 --force --quiet
	$(BIN)/hosejax koopman sweeps/synthetic/snapshots.h5 --out sweeps/synthetic/koopman.h5 --force
	$(BIN)/hosejax plot sweeps/synthetic/koopman.h5
	@# the flapping pipe past its flutter boundary, filmed, tracked and analysed (the README's walk-through)
	$(BIN)/hosejax synth --pipe --u 5.4 --out sweeps/flapping --noise 2 --force
	$(BIN)/hosejax track --left sweeps/flapping/left --right sweeps/flapping/right \
	  --rest-left sweeps/flapping/rest_left.png --rest-right sweeps/flapping/rest_right.png \
	  --dt 0.025 --out sweeps/flapping/snapshots.h5 --force --quiet
	$(BIN)/hosejax koopman sweeps/flapping/snapshots.h5 --out sweeps/flapping/koopman.h5 --force
	$(BIN)/hosejax plot sweeps/flapping/koopman.h5
	@echo "done: results (.h5) and figures (.png) are in sweeps/"

## The test suite (float64 everywhere; a few minutes on 2 cores).
test: $(STAMP)
	$(BIN)/python -m pytest

## Benchmarks: hosejax side by side with numpy/scipy; JSON records in benchmarks/results/.
bench: $(STAMP)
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

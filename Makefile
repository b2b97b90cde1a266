# `make demo` and `make test` set themselves up: a virtual environment under .venv with the
# package and its test extras, rebuilt when pyproject.toml changes.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint synth clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fisheye run configs/sample_block.yaml

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The slow tests measure detection on the full-size block: render it once (about 3 min).
FULL_BLOCK := build/synth_full/truth/observations.csv
$(FULL_BLOCK): configs/synth_full.yaml | $(STAMP)
	$(BIN)/fisheye synth configs/synth_full.yaml --out build/synth_full

bench: $(STAMP) $(FULL_BLOCK)
	$(BIN)/python -m pytest -q -m slow
	$(BIN)/python -m bench

lint: $(STAMP)
	$(BIN)/ruff check pipeline tests bench

synth: $(STAMP)
	$(BIN)/fisheye synth configs/synth_full.yaml --out build/synth_full

clean:
	rm -rf $(VENV) build out runs .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

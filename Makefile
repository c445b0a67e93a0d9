# Two commands set up a fresh machine (each creates .venv with Python 3.12 first):
#   make demo   the main job on the embedded default (Metaworld demo episodes + the real fixture)
#   make test   lint + the test suite
SHELL := /bin/bash
VENV := .venv
BIN := $(VENV)/bin
DEMO_CORPUS ?= corpora/demo

.PHONY: demo test bench clean

$(BIN)/.installed: pyproject.toml
	@test -x $(BIN)/python || { py=$$(scripts/find-python.sh) && "$$py" -m venv $(VENV); }
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,sim]"
	@touch $@

demo: $(BIN)/.installed
	$(BIN)/grm ingest --catalog catalogs/metaworld-demo.yaml --catalog catalogs/robo-dopamine-example.yaml \
		--corpus $(DEMO_CORPUS)

test: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/pytest

bench: $(BIN)/.installed
	$(BIN)/python bench/ingest.py
	$(BIN)/python bench/datagen.py

clean:
	rm -rf $(VENV) corpora .pytest_cache .ruff_cache

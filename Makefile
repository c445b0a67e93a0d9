# Two commands set up a fresh machine (each creates .venv with Python 3.12 first):
#   make demo   the main job on the embedded default (Metaworld demo episodes + the real fixture)
#   make test   lint + the test suite
SHELL := /bin/bash
VENV := .venv
BIN := $(VENV)/bin
DEMO_CORPUS ?= corpora/demo
DEMO_RUN ?= runs/demo-compact

.PHONY: demo test bench mutate clean browser screenshots

$(BIN)/.installed: pyproject.toml
	@test -x $(BIN)/python || { py=$$(scripts/find-python.sh) && "$$py" -m venv $(VENV); }
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,sim,ray,annotate-web,serve]"
	@touch $@

# The main job: every stage, on the embedded default, ending with the evaluation report on held-out episodes.
demo: $(BIN)/.installed
	$(BIN)/grm ingest --catalog catalogs/metaworld-demo.yaml --catalog catalogs/robo-dopamine-example.yaml \
		--corpus $(DEMO_CORPUS)
	$(BIN)/grm keyframes --corpus $(DEMO_CORPUS)
	$(BIN)/grm sample --corpus $(DEMO_CORPUS) --chunk-size 20 --chunk-size metaworld-demo=5
	$(BIN)/grm pairs --corpus $(DEMO_CORPUS) --view-dropout 0.1 --context-dropout 0.1
	$(BIN)/grm frames --corpus $(DEMO_CORPUS)
	$(BIN)/grm stats --corpus $(DEMO_CORPUS)
	$(BIN)/grm annotate propose --corpus $(DEMO_CORPUS)
	$(BIN)/grm annotate pairs --corpus $(DEMO_CORPUS) --sample 50
	$(BIN)/grm train compact --corpus $(DEMO_CORPUS) --run $(DEMO_RUN) --max-steps 400 --eval-every 100 \
		$$(test -f $(DEMO_RUN)/run.json && echo --resume)
	$(BIN)/grm export hf --corpus $(DEMO_CORPUS) --out $(DEMO_CORPUS)/export/hf
	$(BIN)/grm summary --corpus $(DEMO_CORPUS)
	$(BIN)/grm eval trap --out $(DEMO_CORPUS)/reports/semantic-trap
	$(BIN)/grm eval report --corpus $(DEMO_CORPUS) --run $(DEMO_RUN) --out $(DEMO_CORPUS)/reports/eval

# The browser test runs in a process of its own (bounded): after other tests in the same process it has hung
# waiting on Playwright while the viewer's software rendering spins; alone it takes about a minute.
test: $(BIN)/.installed browser
	$(BIN)/ruff check .
	$(BIN)/pytest --ignore=tests/annotate/test_web_browser.py
	timeout 900 $(BIN)/pytest tests/annotate/test_web_browser.py

# Debian's chromium for the browser tests of `grm annotate serve` (apt-get; nothing to do once installed).
browser:
	@scripts/install-browser.sh

# The screenshots in docs/annotation.md, taken by the browser test.
screenshots: $(BIN)/.installed browser
	GRM_SCREENSHOTS=docs/images $(BIN)/pytest -q tests/annotate/test_web_browser.py

# Mutation testing of the paper's math (slow, not part of `make test`): config in setup.cfg, survivors in docs/mutation.md
mutate: $(BIN)/.installed
	env -u PYTHONPATH $(BIN)/mutmut run
	env -u PYTHONPATH $(BIN)/mutmut results

bench: $(BIN)/.installed
	$(BIN)/python -m bench.ingest
	$(BIN)/python -m bench.datagen
	$(BIN)/python -m bench.pairs
	$(BIN)/python -m bench.train
	$(BIN)/python -m bench.reward
	$(BIN)/python -m bench.decode
	$(BIN)/python -m bench.train_busy
	$(BIN)/python -m bench.serve
	$(BIN)/python -m bench.scale

clean:
	rm -rf $(VENV) corpora runs .pytest_cache .ruff_cache

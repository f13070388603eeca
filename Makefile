# Set-up and main entry points. `make run` and `make test` work on a fresh machine
# (Python >= 3.11 with pip and venv): they create .venv and install pinned versions.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench figures clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/pourbench run --figures paper_figs

test: $(STAMP)
	$(BIN)/python -m pytest -q

# the committed figures, from the committed default run's job files
figures: $(STAMP)
	$(BIN)/pourbench figures results/default --out paper_figs
	$(BIN)/pourbench data describe --plot paper_figs/dataset_card.png > /dev/null

lint: $(STAMP)
	$(BIN)/ruff check pourbench tests benchmarks examples

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache

# Set-up and main entry points. `make run` and `make test` work on a fresh machine
# (Python >= 3.11 with pip and venv): they create .venv and install pinned versions.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run results full robustness paper test test-budget lint bench figures diagnosis development docs clean torch-free

# The lab's draws, fixed before any run on them (issue 33): draw 0 is the reported one
# (results/default, results/paper); phase-bc's design choices are made on DEV_LAB_SEED
# alone (`make development`), which no reported result uses; FRESH_LAB_SEED was neither
# developed on nor reported before phase-bc's defaults were frozen: the robustness
# comparison and the controls run on it, beside draw 0
DEV_LAB_SEED := 1
FRESH_LAB_SEED := 2

# TORCH_INDEX: a wheel index to take torch from first (e.g. PyTorch's CPU-only index, so
# that the pin torch==2.13.0 does not pull the multi-GB CUDA build); see README
TORCH_INDEX ?=

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	if [ -n "$(TORCH_INDEX)" ]; then $(BIN)/pip install --quiet torch==2.13.0 --index-url "$(TORCH_INDEX)"; fi
	$(BIN)/pip install --quiet -c constraints.txt -e ".[torch,test]"
	touch $(STAMP)

setup: $(STAMP)

# the main job: the default benchmark computed here, from scratch, into a git-ignored
# directory (rerun: it resumes), then compared with the committed results/default
run: $(STAMP)
	$(BIN)/pourbench run --out results/local/default --figures results/local/default/figures
	$(BIN)/pourbench compare results/local/default results/default

# The targets below WRITE COMMITTED FOLDERS on purpose (results/README.md lists them):
# regenerate the committed results (results/default, paper_figs) after a change
results: $(STAMP)
	$(BIN)/pourbench run --out results/default --figures paper_figs --profile

# the full protocol (3 folds per split; hours on 2 cores, see README "Where the time goes")
full: $(STAMP)
	$(BIN)/pourbench run --config protocols/full.toml --out results/local/full

# the default protocol on lab draws 0 and FRESH_LAB_SEED (lab 0's jobs are results/default's,
# referred to, not copied): rank agreement in results/robustness, rank plots in paper_figs
robustness: $(STAMP)
	$(BIN)/pourbench robustness --lab-seeds 0,$(FRESH_LAB_SEED) --reuse 0=results/default --out results/robustness --figures paper_figs

# the paper's own experiment (protocols/paper.toml: the learned frc as the environment, lstm
# against dmp, gmr, fpca, the verdict rule): results/paper and the paper's figures, paper_figs/paper
paper: $(STAMP)
	$(BIN)/pourbench run --config protocols/paper.toml --out results/paper --figures paper_figs/paper --profile

# pourbench without torch (a fresh venv, no extras): the classical methods run, lstm names the extra
torch-free:
	benchmarks/torch_free.sh

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

# make test once more, measured: wall against the 4-minute budget, CPU per test file
# (results/bench_test_suite.md; the order tests/conftest.py's LONGEST_FIRST should keep)
test-budget: $(STAMP)
	$(BIN)/python benchmarks/bench_test_suite.py --out results/bench_test_suite.md

# the committed figures, from the committed default run's job files
figures: $(STAMP)
	$(BIN)/pourbench figures results/default --out paper_figs
	$(BIN)/pourbench data describe --plot paper_figs/dataset_card.png > /dev/null

# the result tables of README.md and docs/ (generated blocks) from the committed reports
docs: $(STAMP)
	$(BIN)/pourbench docs README.md docs/*.md

lint: $(STAMP)
	$(BIN)/ruff check pourbench tests benchmarks examples

# every hot path beside its bound on this machine (results/bench_hot_paths.md, quoted by the
# README) and the physics step against its array code (results/bench_physics.txt); the other
# benchmarks/bench_*.py are run one by one
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_hot_paths.py --out results/bench_hot_paths.md
	$(BIN)/python benchmarks/bench_physics.py --out results/bench_physics.txt

# why the paper's LSTM fails in closed loop: results/lstm/; whether phase-bc pours by the
# force: the controls of protocols/phase_bc_controls.toml (its pre-registered tests) on draw 0
# and on the fresh draw, the policy's own jobs taken from results/default and from
# results/robustness (run `make results` and `make robustness` first): results/phase_bc/
CONTROLS := protocols/phase_bc_controls.toml
diagnosis: $(STAMP)
	$(BIN)/python benchmarks/diagnose_lstm.py
	$(BIN)/pourbench run --config $(CONTROLS) --lab-seed 0 --reuse results/default --out results/phase_bc/controls-lab0
	$(BIN)/pourbench run --config $(CONTROLS) --lab-seed $(FRESH_LAB_SEED) --reuse results/robustness/lab-$(FRESH_LAB_SEED) \
		--out results/phase_bc/controls-lab$(FRESH_LAB_SEED)
	$(BIN)/python benchmarks/diagnose_phase_bc.py results/phase_bc/controls-lab0,results/default \
		results/phase_bc/controls-lab$(FRESH_LAB_SEED),results/robustness/lab-$(FRESH_LAB_SEED)

# phase-bc's development: its variants on the development draw (never draw 0 or the fresh one)
development: $(STAMP)
	$(BIN)/python benchmarks/choose_feedback_policy.py --lab-seed $(DEV_LAB_SEED) --out results/phase_bc/development.json

clean:
	rm -rf $(VENV) .pytest_cache

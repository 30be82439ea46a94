# The two commands of the README:
#   make figures   build .venv from envs/, run the default scene, write the report
#   make test      build .venv from envs/, then tests, lint, format check, dry runs
# Everything else here is a helper of those two or a benchmark.
# Another scene: make figures SCENE=configs/paper.yaml (a missing file stops at once, in one
# line; snakemake itself would answer a missing --configfile with a long traceback).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CORES ?= 2
SCENES := config.yaml configs/ci.yaml configs/medium.yaml configs/paper.yaml
SCENE ?= config.yaml
ifneq ($(filter figures report docs,$(MAKECMDGOALS)),)
ifeq ($(wildcard $(SCENE)),)
$(error scene file '$(SCENE)' not found (SCENE=...; the scenes: $(SCENES)))
endif
endif
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
export MPLBACKEND := Agg

.PHONY: figures test test-fast lint format-check dryrun report docs bench bench-quick bench-packings-peer clean venv

venv: $(STAMP)

$(STAMP): envs/requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -r envs/requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

figures: $(STAMP)
	$(BIN)/snakemake --cores $(CORES) --configfile $(SCENE)
	$(BIN)/snakemake --cores 1 --configfile $(SCENE) --report results/report.html

report: $(STAMP)
	$(BIN)/snakemake --cores 1 --configfile $(SCENE) --report results/report.html

# The numbers and figures of README.md and docs/ from a run of the default scene
# (rule `docs`, workflow/rules/docs.smk; blocks whose source is missing stay as they are).
docs: $(STAMP)
	$(BIN)/snakemake --cores $(CORES) --configfile $(SCENE)
	$(BIN)/snakemake --cores $(CORES) docs --configfile $(SCENE)

test: $(STAMP) lint format-check dryrun
	$(BIN)/python -m pytest -n $(CORES) --dist loadgroup --timeout 900 --durations=15

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n $(CORES) -m "not slow and not cluster"

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/snakemake --lint --configfile configs/ci.yaml

format-check: $(STAMP)
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/snakefmt --check Snakefile workflow/rules

dryrun: $(STAMP)
	set -e; for scene in $(SCENES); do \
	  echo "dry run: $$scene"; \
	  $(BIN)/snakemake -n --quiet rules --configfile $$scene; \
	  $(BIN)/snakemake -n --quiet rules --configfile $$scene --workflow-profile profiles/slurm; \
	done

bench-quick: $(STAMP)
	set -e; for b in benchmarks/bench_*.py; do $(BIN)/python $$b --quick; done

bench: $(STAMP)
	set -e; for b in benchmarks/bench_*.py; do $(BIN)/python $$b; done

# The jax-md peer of the packing benchmark, in its own venv (never part of `make test`):
# the peer and our FIRE run alternately in one process tree, five times each, and the
# medians are compared (results/benchmarks/packings_vs_jaxmd.csv and .png).
PEER_VENV := .venv-jaxmd
bench-packings-peer: $(STAMP)
	test -x $(PEER_VENV)/bin/python || $(PYTHON) -m venv $(PEER_VENV)
	$(PEER_VENV)/bin/python -m pip install --quiet jax==0.10.2 jaxlib==0.10.2 jax-md==0.2.29
	$(BIN)/python benchmarks/bench_packings.py --quick --only fire,peer \
	  --peer-python $(PEER_VENV)/bin/python --out results/benchmarks

clean:
	rm -rf results .snakemake .numba_cache logs

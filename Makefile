# lwail: every target runs the set-up first when needed.
PY      := .venv/bin/python
VENV    := .venv/.installed
SCALE   ?= paper
SEEDS   ?= 0-4
export MINARI_DATASETS_PATH ?= $(CURDIR)/.cache/minari

TABLES  := table4 table5 table6 table7 table8 table9 table10
FIGURES := figure8 figure9
RESULTS ?= results
SUITE_ARGS ?=

.PHONY: setup demo test lint format bench clean report figures $(TABLES) $(FIGURES)

setup: $(VENV)

# torch is pinned first so that pip takes the local CPU build instead of a CUDA wheel.
# imitation 1.0.1 pins gymnasium~=0.29 and stable-baselines3~=2.2.1 in its metadata, yet runs on
# the versions installed here (tests/test_imitation_compat.py proves it): install it without
# those stale pins, plus the two runtime needs it imports (tqdm, tensorboard come with us).
$(VENV): pyproject.toml
	python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	$(PY) -m pip install -q --no-deps imitation==1.0.1
	touch $(VENV)

demo: $(VENV)
	.venv/bin/lwail demo

test: $(VENV) lint
	$(PY) -m pytest -q

lint: $(VENV)
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

format: $(VENV)
	.venv/bin/ruff format .
	.venv/bin/ruff check --fix .

bench: $(VENV)
	$(PY) bench/throughput.py
	$(PY) bench/kernels.py
	$(PY) bench/host_ceiling.py
	$(PY) bench/parallel_envs.py

# A suite's grid (it resumes: complete runs are kept), then its report, as two steps so that
# either failing stops make. SUITE_ARGS passes more options: SUITE_ARGS="--address auto".
$(TABLES) $(FIGURES): $(VENV)
	.venv/bin/lwail suite run $@ --scale $(SCALE) --seeds $(SEEDS) --out $(RESULTS) $(SUITE_ARGS)
	.venv/bin/lwail report --suite $@ --results $(RESULTS)

figures: $(FIGURES)

report: $(VENV)
	.venv/bin/lwail report --results $(RESULTS)

clean:
	rm -rf .venv .cache

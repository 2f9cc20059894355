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

.PHONY: setup lock demo test lint format bench clean report tables figures $(TABLES) $(FIGURES)

setup: $(VENV)

# The install is locked: requirements.lock pins every package but imitation (pinned below), as
# `make lock` resolved pyproject.toml's ranges, all from PyPI but torch's build. pip-tools rather
# than uv: pip-compile resolves with pip itself, so it reads pip.conf as the install does; uv
# ignores pip.conf. One pip call installs the lock and the project, so pip checks the project's
# ranges against the pins.
# torch's build comes first, from PyTorch's own index as PyTorch's install instructions give it:
# TORCH=cpu (its CPU wheels, 2 GB less than PyPI's CUDA build on Linux) or a CUDA build
# (TORCH=cu126, after `make clean`), without its dependencies, which come next at the lock's
# pins. The lock pins torch's version alone, which that build satisfies. pip's own sources (pip.conf, PIP_FIND_LINKS) still count: a machine that keeps
# the wheel locally installs it from there, and TORCH_INDEX= (empty) asks PyTorch's index nothing.
# imitation 1.0.1 pins gymnasium~=0.29 and stable-baselines3~=2.2.1 in its metadata, yet runs on
# the versions installed here (tests/test_imitation_compat.py proves it): install it without
# those stale pins (what it imports at run time comes with us, tqdm and tensorboard included).
PIP_VERSION := 26.3.1
PIP_TOOLS_VERSION := 7.7.0
LOCK_ARGS ?=
TORCH ?= cpu
TORCH_INDEX ?= https://download.pytorch.org/whl/$(TORCH)
TORCH_PIN := $(shell grep '^torch==' requirements.lock)

$(VENV): pyproject.toml requirements.lock
	python3 -m venv .venv
	$(PY) -m pip install -q pip==$(PIP_VERSION)
	$(PY) -m pip install -q --no-deps $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) "$(TORCH_PIN)"
	$(PY) -m pip install -q -r requirements.lock -e .
	$(PY) -m pip install -q --no-deps imitation==1.0.1
	touch $(VENV)

# After changing pyproject.toml's dependencies: `make lock`, then `make setup`. The lock's
# versions are kept where they still fit; LOCK_ARGS=--upgrade takes the newest that do. It
# resolves torch's CPU build (TORCH_INDEX), so torch's CUDA libraries stay out of the lock, then
# keeps torch's version alone: the build is `make setup`'s TORCH.
lock:
	python3 -m venv .cache/pip-tools
	.cache/pip-tools/bin/pip install -q pip-tools==$(PIP_TOOLS_VERSION)
	.cache/pip-tools/bin/pip-compile --quiet --allow-unsafe --extra dev --strip-extras \
		$(if $(TORCH_INDEX),--extra-index-url $(TORCH_INDEX)) \
		--no-emit-index-url --no-emit-find-links $(LOCK_ARGS) \
		--output-file requirements.lock pyproject.toml
	sed -i -E 's/^(torch==[^+]+)\+.*/\1/' requirements.lock

demo: $(VENV)
	.venv/bin/lwail demo

# One pytest worker per core (pytest-xdist): the tests are single-threaded runs, each with its
# own data home, temp folders and free ports, so two workers halve CI's wall time on 2 cores.
TEST_WORKERS ?= auto
test: $(VENV) lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --durations=15

lint: $(VENV)
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/lint-imports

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

# The documents' generated tables (between `<!-- lwail table ... -->` markers), from the runs.
tables: $(VENV)
	.venv/bin/lwail report --fill $$(grep -rl '<!-- lwail table ' --include=*.md results bench docs)

clean:
	rm -rf .venv .cache

# xgx — two commands: `make demo` and `make test`. Each bootstraps .venv from nothing.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
APT_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test test-slow lint types bench bench-minigrid bench-objectnav bench-exploit system-deps venv clean

system-deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then echo "apt-get install$$missing"; \
	$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; fi

$(STAMP): pyproject.toml
	$(MAKE) system-deps
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned: the CPU wheel on local disk (any other version pulls a multi-GB build)
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/xgx minigrid --env empty --algo ppo xgx --seeds 0 1 --frames 60000 --jobs 2 --overwrite --out-dir runs/demo

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

types: $(STAMP)
	$(BIN)/mypy

test: lint types
	$(BIN)/pytest -q

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow

# quick throughput checks (JSON); run them on an idle machine
bench: $(STAMP)
	$(BIN)/xgx bench trainer --env empty --frames 100000 --json
	$(BIN)/xgx bench env --resolution 128 --steps 2000 --json
	$(BIN)/xgx bench exploit --json

# the full benchmarks behind results/ (long: see each script's header)
bench-minigrid: $(STAMP)
	benchmarks/minigrid.sh

bench-objectnav: $(STAMP)
	benchmarks/objectnav.sh

bench-exploit: $(STAMP)
	benchmarks/exploit_lastmile.sh

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache

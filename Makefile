# motif-rl: the two newcomer commands are `make demo` and `make test`; both run `make setup`.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.motif-rl-installed

.PHONY: setup venv vulkan assets test lint demo bench clean

setup: venv vulkan assets ## Idempotent: venv + package + Vulkan driver + robot assets

# Reinstall only when pyproject.toml changes (the stamp holds its hash).
venv:
	@if [ ! -x $(BIN)/python ]; then $(PYTHON) -m venv $(VENV); fi
	@want=$$(sha256sum pyproject.toml | cut -d' ' -f1); \
	if [ "$$(cat $(STAMP) 2>/dev/null)" != "$$want" ]; then \
	  echo "[setup] installing motif-rl and its pinned dependencies into $(VENV)"; \
	  $(BIN)/python -m pip install -q --upgrade pip && \
	  $(BIN)/python -m pip install -q -e '.[dev]' && \
	  echo "$$want" > $(STAMP); \
	else echo "[setup] $(VENV) is up to date"; fi

vulkan:
	@bash scripts/install_vulkan.sh

assets: venv
	@$(BIN)/motif-rl assets

lint: venv
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache

test: setup lint
	$(BIN)/python -m pytest -q

demo: setup
	$(BIN)/motif-rl run --recipe quickstart

bench: setup
	@for b in bench/*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info

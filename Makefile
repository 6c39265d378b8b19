# Two commands on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo test lint format bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: venv
	$(BIN)/drillsense reproduce

test: venv
	bash .ci/chromium
	$(BIN)/python -m pytest

lint: venv
	$(BIN)/ruff check src tests examples
	$(BIN)/ruff format --check src tests examples

format: venv
	$(BIN)/ruff format src tests examples
	$(BIN)/ruff check --fix src tests examples

bench: venv
	$(BIN)/drillsense bench

clean:
	rm -rf $(VENV) results $${XDG_CACHE_HOME:-$$HOME/.cache}/drillsense

# Every target creates the virtual environment first when it is missing.
VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin

.PHONY: demo test lint format venv clean

$(BIN)/qp-redundancy: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

venv: $(BIN)/qp-redundancy

demo: venv
	MUJOCO_GL=egl $(BIN)/qp-redundancy run experiments/compare.yaml

test: venv
	$(BIN)/python -m pytest -q

lint: venv
	$(BIN)/ruff check qp_redundancy tests
	$(BIN)/ruff format --check qp_redundancy tests
	$(BIN)/mypy

format: venv
	$(BIN)/ruff format qp_redundancy tests
	$(BIN)/ruff check --fix qp_redundancy tests

clean:
	rm -rf $(VENV) results build dist

# Every target creates the virtual environment first when it is missing.
VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin

.PHONY: demo test venv clean

$(BIN)/qp-redundancy: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

venv: $(BIN)/qp-redundancy

demo: venv
	MUJOCO_GL=egl $(BIN)/qp-redundancy run experiments/compare.yaml

test: venv
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) results

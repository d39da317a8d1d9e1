# Every target creates the virtual environment first when it is missing.
VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin

.PHONY: demo test lint format package-check venv clean

$(BIN)/qp-redundancy: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,ray]'
	touch $@

venv: $(BIN)/qp-redundancy

demo: venv
	MUJOCO_GL=egl $(BIN)/qp-redundancy run experiments/compare.yaml

test: venv
	$(BIN)/python -m pytest -q

lint: venv
	$(BIN)/ruff check qp_redundancy tests examples
	$(BIN)/ruff format --check qp_redundancy tests examples
	$(BIN)/mypy

format: venv
	$(BIN)/ruff format qp_redundancy tests examples
	$(BIN)/ruff check --fix qp_redundancy tests examples

# A wheel built from the checkout, installed in a fresh virtual environment, runs a shipped
# experiment from an empty folder.
package-check: venv
	rm -rf build/pkg && mkdir -p build/pkg/run
	$(BIN)/pip wheel --no-deps --quiet -w build/pkg .
	$(PYTHON) -m venv build/pkg/venv
	build/pkg/venv/bin/pip install --quiet build/pkg/*.whl
	cd build/pkg/run && MUJOCO_GL=egl ../venv/bin/qp-redundancy run compare --set periods=1 --out out --quiet > /dev/null
	test -f build/pkg/run/out/metrics.json && build/pkg/venv/bin/qp-redundancy experiments | grep -q '^compare '
	@echo "package-check: the installed wheel ran 'compare' from an empty folder"

clean:
	rm -rf $(VENV) results build dist

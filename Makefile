# mavmission developer tasks. `make install && make demo` on a fresh machine; `make test`.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
BIN := $(VENV)/bin

.PHONY: install demo test check lint format bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

install: $(PY)
	$(PY) -m pip install --quiet -e '.[dev,batch]'

demo:
	$(BIN)/mavmission demo

test:
	$(PY) -m pytest -n auto -q

lint:
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/mypy mavmission mavmission_entry.py

format:
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

check: lint test

bench:
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) bench/planner.py $(SCENARIOS)
	$(PY) bench/upload.py
	$(PY) bench/download.py

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .pytest_cache .ruff_cache .hypothesis

# mavmission developer tasks. `make install && make demo` on a fresh machine; `make test`.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
BIN := $(VENV)/bin

.PHONY: install demo test check lint format bench clean sitl-test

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

# End to end against real autopilots (tests/test_sitl.py): set MAVMISSION_ARDUPILOT_SITL
# (the arducopter binary) and/or MAVMISSION_PX4_SITL (PX4's run_sitl.sh). SITL listens on
# all interfaces, so the tests run in a private network namespace (only loopback) where
# `unshare -n` is allowed, else on the host. One SITL at a time (-p no:xdist).
SITL_PYTEST = $(PY) -m pytest -p no:xdist -p no:cacheprovider -m sitl -v -rA tests/test_sitl.py $(SITL_ARGS)
sitl-test:
	@if [ -z "$$MAVMISSION_ARDUPILOT_SITL$$MAVMISSION_PX4_SITL" ]; then \
		echo "sitl-test: set MAVMISSION_ARDUPILOT_SITL and/or MAVMISSION_PX4_SITL (see docs/getting-started.md)"; exit 2; fi
	@if unshare -n true 2>/dev/null; then \
		echo "sitl-test: in a private network namespace (unshare -n)"; \
		unshare -n sh -c 'ip link set lo up && exec $(SITL_PYTEST)'; \
	else \
		echo "sitl-test: unshare -n not allowed here; SITL will listen on the host's interfaces"; \
		$(SITL_PYTEST); \
	fi

bench:
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) bench/planner.py $(SCENARIOS)
	$(PY) bench/upload.py
	$(PY) bench/download.py

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .pytest_cache .ruff_cache .hypothesis

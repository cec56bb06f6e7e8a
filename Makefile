# Each target creates .venv when missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test regress mutation bench install clean

$(STAMP): pyproject.toml setup.py pipeline/_native.c bogie_sim/world/_raster.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/bogie-sim reproduce --out runs/paper

# The suite, on every core (pytest-xdist): each test writes only under its own tmp_path.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --durations=15

# The regression guard: every method against experiments/baseline.json, every degradation of
# bogie_sim/trials/regress.py's catalogue caught (CI's second step; minutes: full-size renders).
regress: $(STAMP)
	$(BIN)/python -m pytest -q -m regress

# Mutation score of the code that decides a result (tools/mutation.py; TARGETS= one of its targets).
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,mutation]'
	$(BIN)/python tools/mutation.py $(TARGETS)

# Every speed goal's figure (issue 14) into bench/results.json: about 5 minutes on a quiet machine.
bench: $(STAMP)
	$(BIN)/bogie-sim bench --startup --throughput

clean:
	rm -rf $(VENV) runs .pytest_cache

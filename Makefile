# Every target sets up its own virtual environment when it is missing.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
PYTHON ?= python3

.PHONY: run test bench lint setup clean

# The train extra (torch, for bench/train_edges.py and its tests) is installed too; run time
# does not need it. Installing also compiles the engine's numba kernels once (brushgraph.warm),
# so that a first command or test run loads them instead of compiling for a minute (and two test
# workers do not compile the same kernels side by side).
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,bench,dev,train]'
	$(PY) -m brushgraph.warm
	touch $(STAMP)

setup: $(STAMP)

# make run [PORT=8123]: serve on that port (default 8765) and print the URL to open.
run: $(STAMP)
	$(VENV)/bin/brushgraph run-default $(if $(PORT),--port $(PORT))

# -rs: every skipped test says why (no Chromium, no BRUSHGRAPH_TEST_POSTGRES).
test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadfile -rs

bench: $(STAMP)
	$(PY) -m bench

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check engine events devices simulators brushgraph clients bench tests

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

# Quick start: `make demo` (creates .venv, installs, runs the main job) and `make test`.
PYTHON ?= python3
VENV ?= .venv
# CPU build of PyTorch, pinned here only (pyproject keeps a range); override e.g. TORCH_SPEC="torch==2.5.1".
TORCH_SPEC ?= torch==2.13.0
# Optional extras installed with the package: the tests and Ray (so the Ray backend's tests run).
EXTRAS ?= test,ray
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow bench install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# pip shows its own progress bars on a terminal; each step says what it does and how long it took.
$(STAMP): $(BIN)/python pyproject.toml Makefile
	@echo "== [1/2] PyTorch, CPU build ($(TORCH_SPEC))"; start=$$(date +%s); \
	$(BIN)/python -m pip install --progress-bar on "$(TORCH_SPEC)" && \
	echo "== [1/2] done in $$(( $$(date +%s) - start )) s"
	@echo "== [2/2] the workbench and its dependencies (editable, extras $(EXTRAS))"; start=$$(date +%s); \
	$(BIN)/python -m pip install --progress-bar on -e ".[$(EXTRAS)]" && \
	echo "== [2/2] done in $$(( $$(date +%s) - start )) s"
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/workbench run paper-5.3 --controller nmpc-oc --diagnosis on --out runs/demo

# The default suite (under ten minutes here), spread over TEST_WORKERS processes (pytest-xdist;
# 0 runs it in this one), each test module's tests in one process so that its fixtures are
# made once; the long tests (training runs, Ray, the non-editable install, a killed campaign
# driver) are marked slow and run by test-slow, one at a time, as CI does.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" -n $(TEST_WORKERS) --dist loadscope

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# Every benchmark, one process each; their JSON results are written together into bench.json.
bench: $(STAMP)
	$(BIN)/python scripts/run_benchmarks.py --out bench.json

clean:
	rm -rf $(VENV) runs .pytest_cache

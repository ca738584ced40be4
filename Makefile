# fxts: the two commands of the README are `make demo` and `make test`; both set up first.
.DEFAULT_GOAL := help
SHELL := /bin/bash
PY := .venv/bin/python
OUT ?= runs/demo
# Test files run in parallel, one worker process per core (each run on its own ROS domain id).
TEST_WORKERS ?= auto

.PHONY: help setup demo test bench clean

help:
	@echo "make setup   create .venv, install the pinned wheels, build the workspace (idempotent)"
	@echo "make demo    set up, then run the paper's scenario 1 through launch.py (OUT=$(OUT))"
	@echo "make test    set up, then run the whole test suite (TEST_WORKERS=auto processes; prints the 10 slowest)"
	@echo "make bench   set up, then run the benchmarks (writes bench/results.json)"
	@echo "make clean   remove everything set-up and runs made"

setup:
	@bash tools/setup.sh

demo: setup
	@$(PY) launch.py run --scenario paper1 --out $(OUT) --force

test: setup
	@$(PY) -m pytest tests -n $(TEST_WORKERS) --dist loadfile --durations=10

bench: setup
	@$(PY) -m bench

clean:
	rm -rf .venv build install log runs .pytest_cache bench/results.json
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# Convenience targets; the README's quick-start commands are the contract (they need only Python and pip).
PY ?= python

install:
	$(PY) -m pip install -e ".[dev]"

demo: install
	skyroute plan examples/paper_2d.toml --planner aca --refine --plot --out out

test: install
	$(PY) -m pytest

bench:
	$(PY) -m pip install -e ".[dev,bench]"
	$(PY) -m benchmarks all

.PHONY: install demo test bench

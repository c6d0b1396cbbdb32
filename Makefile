# Every target sets up .venv itself on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help venv test demo regenerate-equations lint format bench clean

help:
	@echo "make demo                  run the built-in scenarios"
	@echo "make test                  run the test suite"
	@echo "make regenerate-equations  re-derive with sympy and rewrite generated/"
	@echo "make lint | format         ruff check / ruff format"
	@echo "make bench                 benchmarks (ratios against in-process baselines)"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(PY) -m docking.examples

regenerate-equations: $(STAMP)
	$(PY) -m derive.emit generated

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: $(STAMP)
	$(PY) -m benchmarks

clean:
	rm -rf $(VENV) build dist *.egg-info demo-output

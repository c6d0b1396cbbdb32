# Every target sets up .venv itself on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help venv test demo regenerate-equations lint format bench bench-update clean docs

help:
	@echo "make demo                  run the built-in scenarios"
	@echo "make test                  run the test suite"
	@echo "make regenerate-equations  re-derive with sympy and rewrite generated/"
	@echo "make lint | format         ruff check / ruff format"
	@echo "make bench                 benchmarks (ratios against in-process baselines; results in benchmarks/out/)"
	@echo "make bench-update          the same, writing benchmarks/results*.json and the README table"
	@echo "make docs                  docs/derivation.pdf from the LaTeX export (needs pdflatex)"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

venv: $(STAMP)

# One worker per core (pytest-xdist); a module's tests stay on one worker, and
# the modules sharing the session's derivation on one (tests/conftest.py).
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist loadgroup

# The built-in scenarios: summaries on stdout, figures in demo-output/
# (impact-bounce is an impact alone: no maneuver, no time histories to draw;
# probe-drogue: from first touch through the bumps to capture, retraction and latch;
# soft-capture: the impedance mechanism, its tracking error; README figure: docking run
# soft-capture --plot docs --compare-stiffness 0.1,1,10, keeping the comparison figure).
demo: $(STAMP)
	@for s in paper-example-1 paper-example-2 idss-3d torque-free-capture probe-drogue soft-capture; do \
	  echo "== docking run $$s --plot demo-output"; \
	  $(VENV)/bin/docking run $$s --plot demo-output || exit $$?; \
	  echo; \
	done
	@echo "== docking run impact-bounce"
	@$(VENV)/bin/docking run impact-bounce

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

# The same, writing the tracked benchmarks/results*.json and the README's table.
bench-update: $(STAMP)
	$(PY) -m benchmarks --update

# The standalone LaTeX document (docking.latex(standalone=True)) -> docs/derivation.pdf,
# and the Example 2 latch figure of docs/derivation.md (docs/render.py).
docs: $(STAMP)
	@if ! command -v pdflatex >/dev/null 2>&1; then \
	  echo "make docs: no TeX engine found (pdflatex is not on PATH), so docs/derivation.pdf was not built." >&2; \
	  echo "  Install one, e.g. apt-get install texlive-latex-base texlive-latex-recommended." >&2; \
	  echo "  The LaTeX source needs none: python -c 'import docking; print(docking.latex(standalone=True))'" >&2; \
	  exit 1; \
	fi
	$(PY) docs/render.py

clean:
	rm -rf $(VENV) build dist *.egg-info demo-output

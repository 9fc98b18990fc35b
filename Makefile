# spacemanip — every target sets up its own environment on a machine that has only Python.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup derive derive-check test bench lint demo tune clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the package with its test tools

derive: $(STAMP)  ## regenerate generated/ from derive/ (deterministic)
	PYTHONHASHSEED=0 $(PY) -m derive

derive-check: $(STAMP)  ## fail when generated/ is not what derive/ produces now
	PYTHONHASHSEED=0 $(PY) -m derive --check

test: $(STAMP)  ## the test suite
	$(PY) -m pytest -q

bench: $(STAMP)  ## speed, side by side with baselines, as ratios
	$(PY) -m benchmarks

demo: $(STAMP)  ## the paper's Section 4 case: metrics, verdict, plots and data in out/paper
	$(VENV)/bin/spacemanip simulate --out out/paper

tune: $(STAMP)  ## design the gains over 1e2–1e6 N/m and write the defaults that simulate uses
	$(VENV)/bin/spacemanip tune --gains spacemanip/data/gains.toml --out spacemanip/data/gains.toml --json out/tune/report.json --plots out/tune

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache

# spacemanip — every target sets up its own environment on a machine that has only Python.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# The configuration plant, example and fmu are built for (spacemanip/data's presets): paper (default) or flight.
PRESET ?= paper
SUFFIX := $(if $(filter-out paper,$(PRESET)),-$(PRESET))
PLANT  := build/plant$(SUFFIX)

.PHONY: setup docs derive derive-check test bench lint demo tune plant example fmu wheel-check clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the package with its test tools

DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)  ## the documentation site (Sphinx, gallery run from examples/), warnings as errors: build/docs/html
	$(VENV)/bin/sphinx-build -W --keep-going -b html -j 1 docs build/docs/html
	@echo "docs: build/docs/html/index.html"

derive: $(STAMP)  ## regenerate generated/ from derive/ (deterministic)
	PYTHONHASHSEED=0 $(PY) -m derive

derive-check: $(STAMP)  ## fail when generated/ is not what derive/ produces now
	PYTHONHASHSEED=0 $(PY) -m derive --check

test: $(STAMP)  ## the test suite, a file per worker process on up to 4 cores (pytest-xdist)
	$(PY) -m pytest -q -n auto --maxprocesses=4 --dist loadfile

BENCH_STAMP := $(VENV)/.bench-installed
$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)  ## speed, side by side with baselines (MuJoCo's among them), as ratios; also docs/performance/bench.md
	$(PY) -m benchmarks --markdown docs/performance/bench.md

demo: $(STAMP)  ## the paper's Section 4 case: metrics, verdict, plots and data in out/paper
	$(VENV)/bin/spacemanip simulate --out out/paper

tune: $(STAMP)  ## design the gains over 1e2–1e6 N/m and write the defaults that simulate uses (exit 1, a failed verdict, is reported, not an error of make)
	$(VENV)/bin/spacemanip tune --gains spacemanip/data/gains.toml --out spacemanip/data/gains.toml --json out/tune/report.json --plots out/tune; test $$? -le 1

plant: $(STAMP)  ## the plant as C (sm_plant.h) for PRESET's variant: build/plant[-PRESET]/libspacemanip_plant.{a,so}, its headers and its case (rebuilt only when its sources change)
	$(PY) -m spacemanip.hil.build --out $(PLANT) --case $(PLANT)/$(PRESET)_case.txt --preset $(PRESET)

example: plant build/example/$(PRESET)_case  ## PRESET's case from C alone (examples/paper_case): build/example/trajectory[-PRESET].csv
	build/example/$(PRESET)_case $(PLANT)/$(PRESET)_case.txt build/example/trajectory$(SUFFIX).csv
	@echo "example: build/example/trajectory$(SUFFIX).csv"

build/example/$(PRESET)_case: examples/paper_case/main.c $(PLANT)/libspacemanip_plant.a
	mkdir -p build/example
	$${CC:-cc} -O2 -I$(PLANT) examples/paper_case/main.c $(PLANT)/libspacemanip_plant.a -lm -o $@

fmu: $(STAMP)  ## an FMI 2.0 co-simulation FMU of PRESET's plant: build/fmu[-PRESET]/spacemanip_plant.fmu
	$(PY) -m spacemanip.hil.fmu --out build/fmu$(SUFFIX) --preset $(PRESET)

wheel-check: $(STAMP)  ## build the (platform) wheel, install it in a fresh venv, run the paper's case with its own compiled model (none built into the cache) and a shipped campaign from an empty folder
	rm -rf build/wheel-check && mkdir -p build/wheel-check
	$(PY) -m pip wheel --quiet --no-deps . -w build/wheel-check
	$(PYTHON) -m venv build/wheel-check/venv
	build/wheel-check/venv/bin/pip install --quiet build/wheel-check/spacemanip-*.whl
	run=$$(mktemp -d) && cd $$run && SPACEMANIP_CACHE=$$run/cache $(CURDIR)/build/wheel-check/venv/bin/spacemanip simulate --quiet --out paper \
	  && { test -z "$$(find $$run/cache -name '*.so' 2>/dev/null)" || { echo "wheel-check: the wheel's own library was not used (it compiled into the cache)"; exit 1; }; } \
	  && $(CURDIR)/build/wheel-check/venv/bin/spacemanip --version \
	  && $(CURDIR)/build/wheel-check/venv/bin/spacemanip keys surface > /dev/null \
	  && $(CURDIR)/build/wheel-check/venv/bin/spacemanip tune --help > /dev/null \
	  && $(CURDIR)/build/wheel-check/venv/bin/spacemanip campaign run paper_envelope --runs 4 --workers 1 --out envelope \
	  && $(CURDIR)/build/wheel-check/venv/bin/spacemanip campaign report envelope \
	  && $(CURDIR)/build/wheel-check/venv/bin/python -c "import importlib.util as u, sys; \
	  bad = [m for m in ('derive', 'generated', 'gain_design', 'sympy') if u.find_spec(m)]; \
	  sys.exit(f'installed beside the wheel: {bad}' if bad else 0)" && ls paper envelope/report && rm -rf $$run

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build
